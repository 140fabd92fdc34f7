# dempref::common: building blocks every layer may use, with no knowledge of domains, learning or
# the bus: the executor every fan-out runs on (Executor, ParallelFor) and strict reading of JSON
# options.
add_library(dempref_common STATIC executor.cpp parallel_for.cpp)
add_library(dempref::common ALIAS dempref_common)
target_include_directories(dempref_common PUBLIC ${DEMPREF_SOURCE_DIR})
target_link_libraries(dempref_common PUBLIC nlohmann_json::nlohmann_json Threads::Threads)
