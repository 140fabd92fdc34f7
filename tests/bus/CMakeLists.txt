# dempref::bus: checksum, validation, Bus over memq, sample-set transfer; udpm inside a private
# network namespace; both tcpq hubs (TCPService, dempref-hub); and a 1.6 MB message between simulated hosts.
set(bus_tests checksum validation bus sample_set auth)
foreach(t IN LISTS bus_tests)
  dempref_add_test(bus_${t}_test SOURCES ${t}_test.cpp LIBS dempref::bus LABELS bus TIMEOUT 60)
endforeach()

# Re-executes itself under scripts/netns/private-net.sh, so udpm never leaves its namespace.
dempref_add_test(bus_udpm_test SOURCES udpm_test.cpp LIBS dempref::bus LABELS bus TIMEOUT 60)

# A small program for the shell tests: sends and receives sample sets and a 1.6 MB message.
add_executable(bus_probe bus_probe.cpp)
target_link_libraries(bus_probe PRIVATE dempref::bus CLI11::CLI11)

add_test(NAME bus_tcp_hub
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tcp_hub_test.sh $<TARGET_FILE:bus_probe> $<TARGET_FILE:dempref-hub>)
add_test(NAME bus_three_hosts
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/three_hosts_test.sh $<TARGET_FILE:bus_probe>)
# 77: the machine cannot make the namespaces (no unshare / not root): skipped, not failed.
set_tests_properties(bus_tcp_hub bus_three_hosts PROPERTIES LABELS "bus;netns" TIMEOUT 90 SKIP_RETURN_CODE 77)
