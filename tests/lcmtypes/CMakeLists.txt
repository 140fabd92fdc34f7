# The generated types: every message round-trips; hostile length fields are refused by the
# hardened decoders; the Java jar for lcm-spy holds every type.
dempref_add_test(lcmtypes_test SOURCES lcmtypes_test.cpp LIBS dempref::lcmtypes LABELS lcmtypes TIMEOUT 60)

if(DEMPREF_LCMTYPES_JAR)
  add_test(NAME lcmtypes_jar_check
           COMMAND ${DEMPREF_SOURCE_DIR}/scripts/lcm-spy.sh --check --jar ${DEMPREF_LCMTYPES_JAR})
  set_tests_properties(lcmtypes_jar_check PROPERTIES LABELS "lcmtypes" TIMEOUT 60)
endif()
