# Google Benchmark of the learning hot paths: query objectives (the optimiser's inner loop) and the sampler.
find_package(benchmark REQUIRED)
add_executable(bench_learning bench_learning.cpp)
target_link_libraries(bench_learning PRIVATE dempref::learning benchmark::benchmark)
