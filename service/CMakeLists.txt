# dempref::service: what every process of the distributed service shares: the query-request codec
# and the runnable task a worker makes of it, session following, stats files, signals, command-line
# flags and the guard around main().
add_library(dempref_service
  query_task.cpp session_follower.cpp session_tracker.cpp service_common.cpp)
add_library(dempref::service ALIAS dempref_service)
target_link_libraries(dempref_service
  PUBLIC dempref::optimisation dempref::bus nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE spdlog::spdlog fmt::fmt)
