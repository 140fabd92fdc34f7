# Placeholder until the lander domain lands.
add_library(dempref_lander INTERFACE)
add_library(dempref::lander ALIAS dempref_lander)
