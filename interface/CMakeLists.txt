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
