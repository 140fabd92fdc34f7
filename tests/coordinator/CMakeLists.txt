dempref_add_test(session_test SOURCES session_test.cpp LIBS dempref::session)
dempref_add_test(all_domains_session_test SOURCES all_domains_session_test.cpp LIBS dempref::session)
