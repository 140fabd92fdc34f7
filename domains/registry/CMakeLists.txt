# dempref::domains: MakeDomain(), DomainNames() and DefaultTrueWeight(): the registry of every domain
# (declared in domains/domain.hpp; a folder of its own because it depends on all the domains).
add_library(dempref_domains domain_registry.cpp)
add_library(dempref::domains ALIAS dempref_domains)
target_link_libraries(dempref_domains PUBLIC dempref::domain_api dempref::driver dempref::lander dempref::fetch)
