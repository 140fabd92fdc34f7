dempref_add_test(query_optimizer_test SOURCES query_optimizer_test.cpp LIBS dempref::optimisation)
dempref_add_test(demonstrations_test SOURCES demonstrations_test.cpp LIBS dempref::optimisation)
dempref_add_test(parallel_for_test SOURCES parallel_for_test.cpp LIBS dempref::optimisation)
