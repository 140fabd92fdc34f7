# User-facing tools.
add_library(dempref_cli_json cli_json.cpp)
target_link_libraries(dempref_cli_json PUBLIC dempref::session)

add_executable(dempref dempref_main.cpp)
target_link_libraries(dempref PRIVATE dempref_cli_json CLI11::CLI11)

if(DEMPREF_BUILD_BENCHMARKS)
  add_executable(bench_query bench_query.cpp)
  target_link_libraries(bench_query PRIVATE dempref::session CLI11::CLI11)
endif()

# The distributed service's interface processes (simulated person, terminal) and test tools.
add_library(dempref_interface interface_client.cpp)
target_link_libraries(dempref_interface PUBLIC dempref::workers dempref::bus PRIVATE spdlog::spdlog fmt::fmt)

add_executable(dempref-human human_main.cpp)
target_link_libraries(dempref-human PRIVATE dempref_interface dempref::session CLI11::CLI11 spdlog::spdlog)

add_executable(dempref-terminal terminal_main.cpp)
target_link_libraries(dempref-terminal PRIVATE dempref_interface CLI11::CLI11 spdlog::spdlog)

add_executable(dempref-inject inject_main.cpp)
target_link_libraries(dempref-inject PRIVATE dempref::workers dempref::bus CLI11::CLI11 spdlog::spdlog)

if(DEMPREF_BUILD_BENCHMARKS)
  add_executable(bench_service bench_service.cpp)
  target_link_libraries(bench_service PRIVATE dempref::coordinator CLI11::CLI11 spdlog::spdlog)
endif()
