dempref_add_test(all_domains_test SOURCES all_domains_test.cpp LIBS dempref::domains LABELS domains)
dempref_add_test(trajectory_io_test SOURCES trajectory_io_test.cpp LIBS dempref::domains LABELS domains)
# The geometry ViewerJson gives the web page, against the domains' own numbers.
dempref_add_test(viewer_geometry_test SOURCES viewer_geometry_test.cpp LIBS dempref::domains LABELS domains)
