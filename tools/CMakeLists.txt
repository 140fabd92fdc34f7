# User-facing tools.
add_library(dempref_cli_json cli_json.cpp)
target_link_libraries(dempref_cli_json PUBLIC dempref::session)

add_executable(dempref dempref_main.cpp)
target_link_libraries(dempref PRIVATE dempref_cli_json CLI11::CLI11)

if(DEMPREF_BUILD_BENCHMARKS)
  add_executable(bench_query bench_query.cpp)
  target_link_libraries(bench_query PRIVATE dempref::session CLI11::CLI11)
endif()
