dempref_add_test(session_test SOURCES session_test.cpp LIBS dempref::session)
dempref_add_test(all_domains_session_test SOURCES all_domains_session_test.cpp LIBS dempref::session)
dempref_add_test(demonstration_quality_test SOURCES demonstration_quality_test.cpp LIBS dempref::session)
# The coordinator of the distributed service, over memq:// (one process, deterministic).
dempref_add_test(distributed_query_generator_test SOURCES distributed_query_generator_test.cpp
  LIBS dempref::coordinator LABELS coordinator TIMEOUT 120)
dempref_add_test(lcm_answer_source_test SOURCES lcm_answer_source_test.cpp
  LIBS dempref::coordinator LABELS coordinator TIMEOUT 60)
