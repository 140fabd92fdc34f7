# Driver: two cars, Euler dynamics, analytic feature derivatives (reference facts §2).
add_library(dempref_driver driver_domain.cpp)
add_library(dempref::driver ALIAS dempref_driver)
target_link_libraries(dempref_driver PUBLIC dempref::domain_api)
