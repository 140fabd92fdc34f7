# dempref::common: header-only building blocks every layer may use, with no knowledge of domains,
# learning or the bus: the executor (ParallelFor) and strict reading of JSON options.
add_library(dempref_common INTERFACE)
add_library(dempref::common ALIAS dempref_common)
target_include_directories(dempref_common INTERFACE ${DEMPREF_SOURCE_DIR})
target_link_libraries(dempref_common INTERFACE nlohmann_json::nlohmann_json Threads::Threads)
