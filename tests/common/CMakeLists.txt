dempref_add_test(executor_test SOURCES executor_test.cpp LIBS dempref::common)
dempref_add_test(parallel_for_test SOURCES parallel_for_test.cpp LIBS dempref::common)
dempref_add_test(json_option_test SOURCES json_option_test.cpp LIBS dempref::common)
