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
# The objective's kernels must give the same bits on every instruction set: no a * b + c fused
# into one rounding where the target has FMA (AVX-512 does).
set_source_files_properties(query_objective.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

if(DEMPREF_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
