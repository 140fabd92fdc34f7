# What the interfaces do with a person's input and how the terminal draws a query (no processes).
dempref_add_test(interface_client_test SOURCES interface_client_test.cpp LIBS dempref::interface)
# dempref-web's state machine and page geometry, and its HTTP side over the loopback.
dempref_add_test(web_state_test SOURCES web_state_test.cpp LIBS dempref::web LABELS web)
dempref_add_test(demonstration_recorder_test SOURCES demonstration_recorder_test.cpp LIBS dempref::web LABELS web)
dempref_add_test(learning_view_test SOURCES learning_view_test.cpp LIBS dempref::web LABELS web)
dempref_add_test(web_server_test SOURCES web_server_test.cpp LIBS dempref::web PkgConfig::HTTPLIB LABELS web)

# The page in headless Chromium (Debian's chromium, driven by playwright-core from
# interface/web/node_modules) against real sessions: scripts/launch.sh --interface web, a
# coordinator and a worker over real LCM in a private namespace. Screenshots of every domain's
# query view and the processes' logs are kept in web-artefacts/ of the build folder.
find_program(DEMPREF_NODE node)
find_program(DEMPREF_CHROMIUM chromium)
if(NOT DEMPREF_NODE OR NOT DEMPREF_CHROMIUM)
  message(WARNING "node or chromium not found: the web_page tests will fail (run scripts/install-deps.sh)")
endif()
foreach(case demonstrate demonstrate-lander demonstrate-fetch driver lander fetch token)
  add_test(NAME web_page_${case}
    COMMAND ${DEMPREF_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/web/page_test.mjs ${case})
  set_tests_properties(web_page_${case} PROPERTIES LABELS web TIMEOUT 420
    ENVIRONMENT "DEMPREF_SOURCE_DIR=${DEMPREF_SOURCE_DIR};DEMPREF_BUILD_DIR=${CMAKE_BINARY_DIR};DEMPREF_WEB_ARTEFACTS=${CMAKE_BINARY_DIR}/web-artefacts;DEMPREF_CHROMIUM=${DEMPREF_CHROMIUM}")
endforeach()
