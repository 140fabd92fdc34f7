# Multiprocess tests of the distributed service: real coordinator, worker, interface and injector
# processes over real LCM. Each test program re-executes itself in a network namespace made by
# scripts/netns/ (private-net.sh, or three-hosts.sh for the three-host test), and ctest runs every
# test case as its own process, so each test has a namespace of its own. RUN_SERIAL: they time
# processes against each other and must not share the 2 cores with other tests.
set(service_executables dempref-coordinator dempref-worker dempref-human dempref-terminal dempref-inject)
# lcm-logger (used by scripts/launch.sh --log) and lcm-logplayer come with liblcm-bin; without
# lcm-logplayer the recording test skips its replay half.
find_program(LCM_LOGPLAYER lcm-logplayer)
if(NOT LCM_LOGPLAYER)
  set(LCM_LOGPLAYER "")
endif()

function(dempref_add_service_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE dempref::session dempref::bus PkgConfig::LCM GTest::gtest)
  target_compile_definitions(${name} PRIVATE
    DEMPREF_SOURCE_DIR="${DEMPREF_SOURCE_DIR}"
    DEMPREF_BINARY_DIR="${CMAKE_BINARY_DIR}"
    DEMPREF_COORDINATOR_BIN="$<TARGET_FILE:dempref-coordinator>"
    DEMPREF_WORKER_BIN="$<TARGET_FILE:dempref-worker>"
    DEMPREF_HUMAN_BIN="$<TARGET_FILE:dempref-human>"
    DEMPREF_TERMINAL_BIN="$<TARGET_FILE:dempref-terminal>"
    DEMPREF_INJECT_BIN="$<TARGET_FILE:dempref-inject>"
    DEMPREF_LCM_LOGPLAYER="${LCM_LOGPLAYER}")
  add_dependencies(${name} ${service_executables})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE)
  dempref_label_tests(${name} "multiprocess;netns")
endfunction()

dempref_add_service_test(service_session_test)
dempref_add_service_test(service_three_hosts_test)

dempref_add_service_test(coordinator_resume_test)
dempref_add_service_test(service_weak_answers_test)
dempref_add_service_test(service_speculation_test)
