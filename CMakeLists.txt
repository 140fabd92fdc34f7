cmake_minimum_required(VERSION 3.25)
project(dempref VERSION 0.1.0 LANGUAGES C CXX)

# DemPref: learning reward functions from demonstrations and ranked queries.
# Folders are libraries with one job; dependencies run one way (see README, "Layout"):
#   common <- domains <- learning <- optimisation <- session
#   common <- lcmtypes <- bus
#   session, bus <- service <- coordinator / workers / interface <- tools

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DEMPREF_BUILD_TESTS "Build the unit and multiprocess tests" ON)
option(DEMPREF_BUILD_BENCHMARKS "Build the benchmarks" ON)

add_compile_options(-Wall -Wextra -Wpedantic)

# Sanitizer builds (scripts/sanitize.sh): every target, the tests' own processes included.
set(DEMPREF_SANITIZE "" CACHE STRING "sanitizers for every target: address,undefined or thread")
if(DEMPREF_SANITIZE)
  add_compile_options(-fsanitize=${DEMPREF_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${DEMPREF_SANITIZE})
endif()
# libFuzzer targets (tests/fuzz, clang only): every library gets the fuzzer's coverage counters.
option(DEMPREF_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
if(DEMPREF_BUILD_FUZZERS)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(box2d REQUIRED)
find_package(mujoco REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
find_program(LCM_GEN lcm-gen REQUIRED)

# Resources (the Fetch model) are found next to the sources at build time and installed alongside.
set(DEMPREF_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}")

add_subdirectory(common)
add_subdirectory(lcmtypes)
add_subdirectory(bus)
add_subdirectory(hub)
add_subdirectory(domains)
add_subdirectory(learning)
add_subdirectory(optimisation)
add_subdirectory(session)
add_subdirectory(service)
add_subdirectory(coordinator)
add_subdirectory(workers)
add_subdirectory(interface)
add_subdirectory(tools)

if(DEMPREF_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
