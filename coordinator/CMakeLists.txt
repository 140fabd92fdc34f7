# The learning session (in-process loop; the LCM coordinator builds on it).
add_library(dempref_session session.cpp)
add_library(dempref::session ALIAS dempref_session)
target_link_libraries(dempref_session PUBLIC dempref::optimisation)
