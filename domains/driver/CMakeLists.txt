# Driver: two cars, Euler dynamics, analytic feature derivatives (reference facts §2).
add_library(dempref_driver driver_domain.cpp)
add_library(dempref::driver ALIAS dempref_driver)
target_link_libraries(dempref_driver PUBLIC dempref::domain_api)

if(DEMPREF_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_driver bench/bench_driver.cpp)
  target_link_libraries(bench_driver PRIVATE dempref::driver benchmark::benchmark)
endif()
