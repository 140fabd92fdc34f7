# dempref::bus: the LCM transport (typed publish/subscribe, validation, sample-set transfer).
add_library(dempref_bus
  auth.cpp
  bus.cpp
  checksum.cpp
  ids.cpp
  messages.cpp
  net_policy.cpp
  sample_set.cpp
  validation.cpp)
add_library(dempref::bus ALIAS dempref_bus)
target_include_directories(dempref_bus PUBLIC ${DEMPREF_SOURCE_DIR})
target_link_libraries(dempref_bus
  PUBLIC dempref::lcmtypes PkgConfig::LCM Eigen3::Eigen
  PRIVATE spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json)

# xxHash (Debian libxxhash-dev) for the sample-set checksum, used header-only (XXH_INLINE_ALL in
# checksum.cpp): nothing to link.
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
target_include_directories(dempref_bus PRIVATE ${XXHASH_INCLUDE_DIR})

# libsodium (Debian libsodium-dev) for the messages' MACs: HMAC-SHA512-256 (bus/auth.hpp).
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
target_link_libraries(dempref_bus PRIVATE PkgConfig::SODIUM)
