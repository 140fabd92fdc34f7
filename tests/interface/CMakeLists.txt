# What the interfaces do with a person's input and how the terminal draws a query (no processes).
dempref_add_test(interface_client_test SOURCES interface_client_test.cpp LIBS dempref::interface LABELS unit interface)
# dempref-web's state machine and page geometry, and its HTTP side over the loopback.
dempref_add_test(web_state_test SOURCES web_state_test.cpp LIBS dempref::web LABELS web)
dempref_add_test(web_server_test SOURCES web_server_test.cpp LIBS dempref::web PkgConfig::HTTPLIB LABELS web)
