# The dempref tool: its JSON input formats (through the library) and the built binary's errors and
# defaults (run as a process on temporary files; no network).
dempref_add_test(cli_json_test SOURCES cli_json_test.cpp LIBS dempref_cli_json LABELS tools)
dempref_add_test(dempref_tool_test SOURCES dempref_tool_test.cpp LIBS nlohmann_json::nlohmann_json LABELS tools)
target_compile_definitions(dempref_tool_test PRIVATE DEMPREF_TOOL_BIN="$<TARGET_FILE:dempref>")
add_dependencies(dempref_tool_test dempref)
# `dempref reproduce --quick` end to end (every experiment's files, resuming): label reproduce.
dempref_add_test(reproduce_test SOURCES reproduce_test.cpp LIBS nlohmann_json::nlohmann_json
                 LABELS reproduce TIMEOUT 900)
target_compile_definitions(reproduce_test PRIVATE DEMPREF_TOOL_BIN="$<TARGET_FILE:dempref>")
add_dependencies(reproduce_test dempref)
# bench_local_search refuses a method label that would break its CSV's columns, naming it.
if(DEMPREF_BUILD_BENCHMARKS)
  add_test(NAME BenchLocalSearch.RefusesALabelThatWouldBreakItsCsv
           COMMAND bench_local_search -c ${DEMPREF_SOURCE_DIR}/configs/driver.json
                   --methods ${CMAKE_CURRENT_SOURCE_DIR}/bad_label_methods.json --csv -)
  set_tests_properties(BenchLocalSearch.RefusesALabelThatWouldBreakItsCsv PROPERTIES LABELS tools
    PASS_REGULAR_EXPRESSION "bad_label_methods.json\\[0\\]\\.label \"lbfgs 4x200, no coarse set\" must not hold a comma")
endif()
