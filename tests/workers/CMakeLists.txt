# The worker side of the distributed service: request codec, session tracking, the worker over memq.
foreach(t query_task session_tracker worker)
  dempref_add_test(workers_${t}_test SOURCES ${t}_test.cpp LIBS dempref::workers LABELS workers TIMEOUT 120)
endforeach()
