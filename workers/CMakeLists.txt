# workers: the LCM worker processes and the protocol pieces the coordinator and interfaces share
# (query request codec, session tracking, stats).
add_library(dempref_workers query_task.cpp session_tracker.cpp service_common.cpp worker.cpp)
add_library(dempref::workers ALIAS dempref_workers)
target_link_libraries(dempref_workers
  PUBLIC dempref::optimisation dempref::bus nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE spdlog::spdlog fmt::fmt)

add_executable(dempref-worker worker_main.cpp)
target_link_libraries(dempref-worker PRIVATE dempref::workers CLI11::CLI11 spdlog::spdlog)
