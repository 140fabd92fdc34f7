dempref_add_test(query_optimizer_test SOURCES query_optimizer_test.cpp LIBS dempref::optimisation)
dempref_add_test(demonstrations_test SOURCES demonstrations_test.cpp LIBS dempref::optimisation)
