dempref_add_test(session_test SOURCES session_test.cpp LIBS dempref::session)
