# Placeholder until the fetch domain lands.
add_library(dempref_fetch INTERFACE)
add_library(dempref::fetch ALIAS dempref_fetch)
