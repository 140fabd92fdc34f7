# The worker over memq:// (one process).
dempref_add_test(workers_worker_test SOURCES worker_test.cpp LIBS dempref::workers LABELS workers TIMEOUT 120)
