dempref_add_test(parallel_for_test SOURCES parallel_for_test.cpp LIBS dempref::common)
