# What the interfaces do with a person's input and how the terminal draws a query (no processes).
dempref_add_test(interface_client_test SOURCES interface_client_test.cpp LIBS dempref::interface)
