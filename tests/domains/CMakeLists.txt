dempref_add_test(all_domains_test SOURCES all_domains_test.cpp LIBS dempref::domains LABELS domains)
dempref_add_test(trajectory_io_test SOURCES trajectory_io_test.cpp LIBS dempref::domains LABELS domains)
