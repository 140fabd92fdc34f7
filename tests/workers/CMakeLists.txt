# The worker over memq:// (one process).
dempref_add_test(workers_worker_test SOURCES worker_test.cpp LIBS dempref::workers LABELS workers TIMEOUT 120)
dempref_add_test(workers_start_time_distribution_test SOURCES start_time_distribution_test.cpp
                 LIBS dempref::workers LABELS workers)
