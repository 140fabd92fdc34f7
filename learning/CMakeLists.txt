# The learning model: answer likelihoods, the posterior, its sampler, query objectives, simulated people.
add_library(dempref_learning
  answer_model.cpp
  posterior.cpp
  sampler.cpp
  posterior_summary.cpp
  query_objective.cpp
  simulated_human.cpp)
add_library(dempref::learning ALIAS dempref_learning)
target_include_directories(dempref_learning PUBLIC ${DEMPREF_SOURCE_DIR})
target_link_libraries(dempref_learning PUBLIC Eigen3::Eigen)

if(DEMPREF_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
