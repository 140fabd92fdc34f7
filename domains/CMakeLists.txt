# The domain interface and trajectory files (no physics here).
add_library(dempref_domain_api domain.cpp trajectory_io.cpp)
add_library(dempref::domain_api ALIAS dempref_domain_api)
target_include_directories(dempref_domain_api PUBLIC ${DEMPREF_SOURCE_DIR})
target_link_libraries(dempref_domain_api PUBLIC dempref::common Eigen3::Eigen nlohmann_json::nlohmann_json)

add_subdirectory(driver)
add_subdirectory(lander)
add_subdirectory(fetch)

add_subdirectory(registry)
