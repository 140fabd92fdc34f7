# Query optimisation (multi-start NLopt / Ipopt) and simulated demonstrations.
add_library(dempref_optimisation query_optimizer.cpp ipopt_solver.cpp demonstrations.cpp)
add_library(dempref::optimisation ALIAS dempref_optimisation)
target_link_libraries(dempref_optimisation
  PUBLIC dempref::domains dempref::learning Threads::Threads
  PRIVATE NLopt::nlopt PkgConfig::IPOPT)
