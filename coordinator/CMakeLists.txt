# The learning session (in-process loop; the LCM coordinator builds on it).
add_library(dempref_session session.cpp demonstration_quality.cpp)
add_library(dempref::session ALIAS dempref_session)
target_link_libraries(dempref_session PUBLIC dempref::optimisation)

# The coordinator of the distributed service: QueryGenerator and AnswerSource over LCM.
add_library(dempref_coordinator distributed_query_generator.cpp lcm_answer_source.cpp status_publisher.cpp)
add_library(dempref::coordinator ALIAS dempref_coordinator)
target_link_libraries(dempref_coordinator
  PUBLIC dempref::session dempref::workers dempref::bus
  PRIVATE spdlog::spdlog fmt::fmt)

add_executable(dempref-coordinator coordinator_main.cpp)
target_link_libraries(dempref-coordinator PRIVATE dempref::coordinator CLI11::CLI11 spdlog::spdlog)
