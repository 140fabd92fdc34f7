# Fetch Reach on MuJoCo 2.2 (reference facts §4): the project's own primitive-geometry Fetch arm
# model, mocap control, averaged features, finite-difference Jacobians restarted from chunk snapshots.

# The model XML is compiled into the library, so binaries run from any directory.
set(DEMPREF_FETCH_MODEL_XML ${CMAKE_CURRENT_SOURCE_DIR}/model/fetch_reach.xml)
set(DEMPREF_FETCH_MODEL_CPP ${CMAKE_CURRENT_BINARY_DIR}/fetch_reach_xml.cpp)
add_custom_command(
  OUTPUT ${DEMPREF_FETCH_MODEL_CPP}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${DEMPREF_FETCH_MODEL_XML} -DOUTPUT=${DEMPREF_FETCH_MODEL_CPP}
          -DNAMESPACE=dempref::fetch_generated -DSYMBOL=kFetchReachXml
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_file.cmake
  DEPENDS ${DEMPREF_FETCH_MODEL_XML} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_file.cmake
  COMMENT "Embedding the Fetch Reach model"
  VERBATIM)

add_library(dempref_fetch
  collision_prefilter.cpp
  fetch_domain.cpp
  fetch_simulator.cpp
  gym_fetch_model.cpp
  mujoco_support.cpp
  ${DEMPREF_FETCH_MODEL_CPP})
add_library(dempref::fetch ALIAS dempref_fetch)
target_link_libraries(dempref_fetch PUBLIC dempref::domain_api mujoco::mujoco PRIVATE Threads::Threads)

if(DEMPREF_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(bench_fetch bench/bench_fetch.cpp)
  target_link_libraries(bench_fetch PRIVATE dempref::fetch benchmark::benchmark)
  # The benchmark compares against gym's original mesh model when the shared reference is present.
  target_compile_definitions(bench_fetch PRIVATE DEMPREF_SHARED_DIR="${DEMPREF_SOURCE_DIR}/../shared")
endif()
