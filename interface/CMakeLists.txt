# dempref::interface: the processes a person (or a simulated one) answers queries through: the
# client that follows a session, receives query_t and sends answer_t until acknowledged, and its
# mains (terminal, simulated person).
add_library(dempref_interface interface_client.cpp)
add_library(dempref::interface ALIAS dempref_interface)
target_link_libraries(dempref_interface PUBLIC dempref::service dempref::bus PRIVATE spdlog::spdlog fmt::fmt)

add_executable(dempref-human human_main.cpp)
target_link_libraries(dempref-human PRIVATE dempref::interface dempref::session CLI11::CLI11 spdlog::spdlog)

add_executable(dempref-terminal terminal_main.cpp)
target_link_libraries(dempref-terminal PRIVATE dempref::interface CLI11::CLI11 spdlog::spdlog)

# dempref-web: the interface for a person in a browser (interface/web/: the server, and the page it
# serves from this source folder; its npm packages come from `npm ci` there, see
# scripts/install-deps.sh).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
add_library(dempref_web web/web_state.cpp web/page_query.cpp web/learning_view.cpp web/web_server.cpp
  web/demonstration_recorder.cpp)
add_library(dempref::web ALIAS dempref_web)
target_link_libraries(dempref_web PUBLIC dempref::interface dempref::domains
  PRIVATE PkgConfig::HTTPLIB spdlog::spdlog fmt::fmt)

add_executable(dempref-web web/web_main.cpp)
target_compile_definitions(dempref-web PRIVATE
  DEMPREF_WEB_ASSETS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/web")
target_link_libraries(dempref-web PRIVATE dempref::web dempref::optimisation CLI11::CLI11 spdlog::spdlog)
