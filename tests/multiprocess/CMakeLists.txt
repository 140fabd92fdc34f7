# Multiprocess tests of the distributed service: real coordinator, worker, interface and injector
# processes over real LCM. Each test program re-executes itself in a network namespace made by
# scripts/netns/ (private-net.sh, or three-hosts.sh for the three-host test), and ctest runs every
# test case as its own process, so each test has a namespace of its own. RUN_SERIAL: they time
# processes against each other and must not share the 2 cores with other tests.
set(service_executables dempref-coordinator dempref-worker dempref-human dempref-terminal dempref-inject
                        dempref-hub)
# lcm-logger (used by scripts/launch.sh --log) and lcm-logplayer come with liblcm-bin; without
# lcm-logplayer the recording test skips its replay half.
find_program(LCM_LOGPLAYER lcm-logplayer)
if(NOT LCM_LOGPLAYER)
  set(LCM_LOGPLAYER "")
endif()

# MAIN OWN: the test has its own main(); otherwise private_net_main.cpp (one private namespace).
function(dempref_add_service_test name)
  cmake_parse_arguments(arg "" "MAIN" "" ${ARGN})
  if(arg_MAIN STREQUAL "OWN")
    add_executable(${name} ${name}.cpp)
  else()
    add_executable(${name} ${name}.cpp private_net_main.cpp)
  endif()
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
dempref_add_service_test(service_three_hosts_test MAIN OWN)  # on three hosts

dempref_add_service_test(coordinator_resume_test)
dempref_add_service_test(service_weak_answers_test)
dempref_add_service_test(service_speculation_test)
dempref_add_service_test(service_simulated_workers_test)

# Faults (docs/robustness.md): a whole session on three simulated hosts under each fault condition
# of scripts/netns/faults.sh, which prints the condition's figures and fails unless every query
# came, every answer was counted once and m per query is the in-process session's. Fewer queries
# and samples than the figures' runs, to stay within a few minutes on 2 cores. The kill conditions
# kill 20 times in one session (the person holds the last answer until all 20 are made).
set(dempref_fault_conditions loss:5 loss:20 loss:40 burst cutoff kill stop stop-cont slow clock)
set(dempref_fault_tests "")
foreach(condition ${dempref_fault_conditions})
  string(REPLACE ":" "" name "faults_${condition}")
  string(REPLACE "-" "_" name "${name}")
  set(queries 6)
  if(condition STREQUAL "kill")
    set(queries 15)
  endif()
  add_test(NAME ${name}
           COMMAND ${DEMPREF_SOURCE_DIR}/scripts/netns/faults.sh --build ${CMAKE_BINARY_DIR}
                   --queries ${queries} --samples 5000 --kills 20 ${condition})
  list(APPEND dempref_fault_tests ${name})
endforeach()
add_test(NAME faults_kill_lander
         COMMAND ${DEMPREF_SOURCE_DIR}/scripts/netns/faults.sh --build ${CMAKE_BINARY_DIR}
                 -c ${DEMPREF_SOURCE_DIR}/configs/lander.json --queries 8 --samples 5000
                 --kills 20 kill)
list(APPEND dempref_fault_tests faults_kill_lander)
# 77: the machine cannot make the namespaces (not root): skipped, not failed. Lander's session and
# its in-process reference took 3 min together at load 20.
set_tests_properties(${dempref_fault_tests} PROPERTIES LABELS "faults;multiprocess;netns"
                     TIMEOUT 300 RUN_SERIAL TRUE SKIP_RETURN_CODE 77)
# 40 % loss took 63-98 s here (quiet, and beside a CPU hog), a third of 300 s: as much room as Lander.
set_tests_properties(faults_kill_lander faults_loss40 PROPERTIES TIMEOUT 600)
