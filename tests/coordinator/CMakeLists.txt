# The coordinator of the distributed service, over memq:// (one process, deterministic).
dempref_add_test(distributed_query_generator_test SOURCES distributed_query_generator_test.cpp
  LIBS dempref::coordinator dempref::workers LABELS coordinator TIMEOUT 120)
dempref_add_test(lcm_answer_source_test SOURCES lcm_answer_source_test.cpp
  LIBS dempref::coordinator LABELS coordinator TIMEOUT 60)
# Its pieces without a bus: the protocol logic (on made-up times) and the candidate check.
foreach(t worker_registry start_scheduler candidate_scorer speculation_plan speculator cpu_accounting)
  dempref_add_test(coordinator_${t}_test SOURCES ${t}_test.cpp
    LIBS dempref::coordinator LABELS coordinator TIMEOUT 60)
endforeach()
