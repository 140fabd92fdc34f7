# Google Benchmark of the learning hot paths: query objectives (the optimiser's inner loop) and the sampler.
find_package(benchmark REQUIRED)
add_executable(bench_learning bench_learning.cpp)
target_link_libraries(bench_learning PRIVATE dempref::learning benchmark::benchmark)
# The fused loop is held to the objective's rules: no FMA on any instruction set.
set_source_files_properties(bench_learning.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
