# dempref::hub: a hub for LCM's tcpq transport (what LCM's Java TCPService does, without its
# per-message delays), and the dempref-hub program.
add_library(dempref_hub tcpq_hub.cpp tcpq_stream.cpp)
add_library(dempref::hub ALIAS dempref_hub)
target_include_directories(dempref_hub PUBLIC ${DEMPREF_SOURCE_DIR})
target_link_libraries(dempref_hub PRIVATE spdlog::spdlog fmt::fmt)

add_executable(dempref-hub hub_main.cpp)
target_link_libraries(dempref-hub
  PRIVATE dempref::hub dempref::service dempref::bus CLI11::CLI11 spdlog::spdlog
          nlohmann_json::nlohmann_json)
