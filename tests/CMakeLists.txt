include(GoogleTest)

# dempref_label_tests(TARGET "label1;label2"): gives every test gtest_discover_tests found in TARGET
# these labels. (Passed through gtest_discover_tests' PROPERTIES, a list keeps only its first item:
# the discovery script flattens it; this include file runs after discovery, with ${TARGET}_TESTS set.)
function(dempref_label_tests target labels)
  if(NOT labels)
    return()
  endif()
  set(file ${CMAKE_CURRENT_BINARY_DIR}/${target}_labels.cmake)
  file(WRITE ${file} "if(${target}_TESTS)\n  set_tests_properties(\${${target}_TESTS} PROPERTIES LABELS \"${labels}\")\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${file})
endfunction()

# dempref_add_test(NAME SOURCES a.cpp b.cpp LIBS lib1 lib2 [LABELS l1 l2] [TIMEOUT s])
# One GoogleTest executable per unit; every TEST becomes its own ctest case.
function(dempref_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    DEMPREF_SOURCE_DIR="${DEMPREF_SOURCE_DIR}"
    DEMPREF_SHARED_DIR="${DEMPREF_SOURCE_DIR}/../shared"
    DEMPREF_BINARY_DIR="${CMAKE_BINARY_DIR}")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT})
  # Every unit test carries "unit" and its folder's name (tests/session -> session), plus LABELS.
  get_filename_component(folder ${CMAKE_CURRENT_SOURCE_DIR} NAME)
  set(labels unit ${folder} ${ARG_LABELS})
  list(REMOVE_DUPLICATES labels)
  dempref_label_tests(${name} "${labels}")
endfunction()

foreach(dir common domains/driver domains/lander domains/fetch domains learning optimisation session
            lcmtypes bus hub service coordinator workers interface tools multiprocess)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
if(DEMPREF_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
