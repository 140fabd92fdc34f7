# dempref::coordinator: the coordinator of the distributed service: the session's QueryGenerator
# and AnswerSource over LCM, and the session status it publishes.
add_library(dempref_coordinator
  distributed_query_generator.cpp worker_registry.cpp start_scheduler.cpp candidate_scorer.cpp
  lcm_answer_source.cpp status_publisher.cpp speculation_plan.cpp speculator.cpp cpu_accounting.cpp)
add_library(dempref::coordinator ALIAS dempref_coordinator)
target_link_libraries(dempref_coordinator
  PUBLIC dempref::session dempref::service dempref::bus
  PRIVATE spdlog::spdlog fmt::fmt)

add_executable(dempref-coordinator coordinator_main.cpp)
target_link_libraries(dempref-coordinator PRIVATE dempref::coordinator CLI11::CLI11 spdlog::spdlog)
