# dempref::workers: the LCM worker process: heartbeats, the sample-set cache, pulling starts and
# running them on its threads, one candidate_t per start; its SIMULATED mode (scaling measurements)
# draws start times from configs/start_times.json.
add_library(dempref_workers worker.cpp start_time_distribution.cpp)
add_library(dempref::workers ALIAS dempref_workers)
target_link_libraries(dempref_workers PUBLIC dempref::service PRIVATE spdlog::spdlog fmt::fmt)
target_compile_definitions(dempref_workers PRIVATE
  DEMPREF_START_TIMES_FILE="${DEMPREF_SOURCE_DIR}/configs/start_times.json")

add_executable(dempref-worker worker_main.cpp)
target_link_libraries(dempref-worker PRIVATE dempref::workers CLI11::CLI11 spdlog::spdlog)
