# User-facing tools.
add_library(dempref_cli_json cli_json.cpp)
target_link_libraries(dempref_cli_json PUBLIC dempref::session)

add_executable(dempref dempref_main.cpp)
target_link_libraries(dempref PRIVATE dempref_cli_json dempref::bus CLI11::CLI11)
target_compile_definitions(dempref PRIVATE
  DEMPREF_REPRODUCE_SCRIPT="${DEMPREF_SOURCE_DIR}/scripts/reproduce.py")

if(DEMPREF_BUILD_BENCHMARKS)
  add_executable(bench_query bench_query.cpp)
  target_link_libraries(bench_query PRIVATE dempref::session CLI11::CLI11)
  add_executable(bench_start_times bench_start_times.cpp)
  target_link_libraries(bench_start_times PRIVATE dempref::session CLI11::CLI11)
  add_executable(bench_local_search bench_local_search.cpp)
  target_link_libraries(bench_local_search PRIVATE dempref::session CLI11::CLI11)
endif()

# Test tools of the distributed service.

add_executable(dempref-inject inject_main.cpp)
target_link_libraries(dempref-inject PRIVATE dempref::service dempref::bus CLI11::CLI11 spdlog::spdlog)

if(DEMPREF_BUILD_BENCHMARKS)
  add_executable(bench_service bench_service.cpp)
  target_link_libraries(bench_service PRIVATE dempref::coordinator CLI11::CLI11 spdlog::spdlog)
  add_executable(bench_auth bench_auth.cpp)
  target_link_libraries(bench_auth PRIVATE dempref::service dempref::bus PkgConfig::LCM CLI11::CLI11)
endif()
