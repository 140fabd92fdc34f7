# The wire protocol: package dempref_lcm, one .lcm file per message.
#   dempref::lcmtypes      INTERFACE library: C++ headers generated into the build tree, on a SYSTEM
#                          include path (the generated code warns under -Wconversion).
#   dempref_lcmtypes_jar   the same types as Java classes, for lcm-spy (scripts/lcm-spy.sh).
# Headers are regenerated whenever a .lcm file (or the hardening script) changes.

set(DEMPREF_LCM_TYPES
  answer_ack_t
  answer_t
  candidate_t
  query_request_t
  query_t
  sample_chunk_t
  sample_resend_t
  session_status_t
  work_grant_t
  work_request_t
  worker_heartbeat_t)
set(DEMPREF_LCM_PACKAGE dempref_lcm)

# A .lcm file that is not listed would silently be left out of the headers and the jar.
file(GLOB lcm_on_disk RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
list(TRANSFORM lcm_on_disk REPLACE "\\.lcm$" "")
list(SORT lcm_on_disk)
set(lcm_listed ${DEMPREF_LCM_TYPES})
list(SORT lcm_listed)
if(NOT lcm_on_disk STREQUAL lcm_listed)
  message(FATAL_ERROR "lcmtypes: DEMPREF_LCM_TYPES (${lcm_listed}) differs from the .lcm files (${lcm_on_disk})")
endif()

set(lcm_raw_dir ${CMAKE_CURRENT_BINARY_DIR}/lcmgen_raw)
set(lcm_cpp_dir ${CMAKE_CURRENT_BINARY_DIR}/cpp)
set(lcm_java_dir ${CMAKE_CURRENT_BINARY_DIR}/java)
set(harden_script ${CMAKE_CURRENT_SOURCE_DIR}/cmake/harden_lcm_header.cmake)

set(lcm_files)
set(cpp_headers)
set(java_sources)
foreach(type IN LISTS DEMPREF_LCM_TYPES)
  set(lcm_file ${CMAKE_CURRENT_SOURCE_DIR}/${type}.lcm)
  set(raw ${lcm_raw_dir}/${DEMPREF_LCM_PACKAGE}/${type}.hpp)
  set(hpp ${lcm_cpp_dir}/${DEMPREF_LCM_PACKAGE}/${type}.hpp)
  set(java ${lcm_java_dir}/${DEMPREF_LCM_PACKAGE}/${type}.java)
  list(APPEND lcm_files ${lcm_file})
  add_custom_command(
    OUTPUT ${hpp}
    COMMAND ${LCM_GEN} --cpp --cpp-std=c++11 --cpp-hpath ${lcm_raw_dir} ${lcm_file}
    COMMAND ${CMAKE_COMMAND} -DIN=${raw} -DOUT=${hpp} -P ${harden_script}
    DEPENDS ${lcm_file} ${harden_script}
    COMMENT "lcm-gen C++ ${type}"
    VERBATIM)
  add_custom_command(
    OUTPUT ${java}
    COMMAND ${LCM_GEN} --java --jpath ${lcm_java_dir} ${lcm_file}
    DEPENDS ${lcm_file}
    COMMENT "lcm-gen Java ${type}"
    VERBATIM)
  list(APPEND cpp_headers ${hpp})
  list(APPEND java_sources ${java})
endforeach()

add_custom_target(dempref_lcmtypes_cpp DEPENDS ${cpp_headers})
add_library(dempref_lcmtypes INTERFACE)
add_library(dempref::lcmtypes ALIAS dempref_lcmtypes)
target_include_directories(dempref_lcmtypes SYSTEM INTERFACE ${lcm_cpp_dir})
target_link_libraries(dempref_lcmtypes INTERFACE PkgConfig::LCM)
add_dependencies(dempref_lcmtypes dempref_lcmtypes_cpp)

# Where the types live, for tests and scripts (lcm-spy.sh --check compares the jar to this list).
set(DEMPREF_LCM_TYPES ${DEMPREF_LCM_TYPES} CACHE INTERNAL "dempref LCM type names")
set(DEMPREF_LCM_DIR ${CMAKE_CURRENT_SOURCE_DIR} CACHE INTERNAL "folder of the .lcm files")

# Java classes for lcm-spy. Optional: without a JDK or liblcm-java the C++ side still builds.
find_package(Java 11 COMPONENTS Development)
pkg_get_variable(LCM_JAVA_CLASSPATH lcm-java classpath)
if(Java_FOUND AND LCM_JAVA_CLASSPATH AND EXISTS ${LCM_JAVA_CLASSPATH})
  include(UseJava)
  add_jar(dempref_lcmtypes_jar
    SOURCES ${java_sources}
    INCLUDE_JARS ${LCM_JAVA_CLASSPATH}
    OUTPUT_NAME dempref_lcmtypes)
  get_target_property(jar_file dempref_lcmtypes_jar JAR_FILE)
  set(DEMPREF_LCMTYPES_JAR ${jar_file} CACHE INTERNAL "jar of the dempref_lcm Java classes")
  set(DEMPREF_LCM_JAVA_CLASSPATH ${LCM_JAVA_CLASSPATH} CACHE INTERNAL "lcm.jar")
else()
  message(WARNING "lcmtypes: no JDK >= 11 or no lcm.jar (liblcm-java); the lcm-spy types jar is not built")
  set(DEMPREF_LCMTYPES_JAR "" CACHE INTERNAL "jar of the dempref_lcm Java classes")
endif()
