dempref_add_test(session_test SOURCES session_test.cpp LIBS dempref::session)
dempref_add_test(all_domains_session_test SOURCES all_domains_session_test.cpp LIBS dempref::session)
dempref_add_test(demonstration_quality_test SOURCES demonstration_quality_test.cpp LIBS dempref::session)
dempref_add_test(session_flags_test SOURCES session_flags_test.cpp LIBS dempref::session CLI11::CLI11)
