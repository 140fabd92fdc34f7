# Lunar Lander (continuous) on Box2D 2.4.1: gym 0.10.8's LunarLanderContinuous-v2 with the reference's
# features (reference facts §3), finite-difference Jacobians restarted from exact chunk snapshots.
add_library(dempref_lander
  box2d_snapshot.cpp
  gym_seeding.cpp
  lander_domain.cpp
  lander_scenario.cpp
  lander_world.cpp)
add_library(dempref::lander ALIAS dempref_lander)
target_link_libraries(dempref_lander PUBLIC dempref::domain_api box2d::box2d)

if(DEMPREF_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_lander bench/bench_lander.cpp)
  target_link_libraries(bench_lander PRIVATE dempref::lander benchmark::benchmark)
endif()
