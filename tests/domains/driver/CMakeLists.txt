dempref_add_test(driver_domain_test SOURCES driver_domain_test.cpp LIBS dempref::driver)
