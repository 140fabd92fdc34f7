#pragma once
// What the JSON fuzz targets share: the input parsed as JSON (nullopt for bytes that are not
// JSON, which every reader refuses before it sees them), and the rule that bad input is refused
// with a clear error: std::invalid_argument or std::runtime_error with a message. Any other
// exception (a library's type_error, out_of_range, bad_alloc) escapes and libFuzzer reports it.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

namespace dempref::fuzz {

inline std::optional<nlohmann::json> ParseJson(const uint8_t* data, std::size_t size) {
  nlohmann::json json = nlohmann::json::parse(data, data + size, nullptr, false);
  if (json.is_discarded()) return std::nullopt;
  return json;
}

// Runs read(); returns whether it accepted the input.
template <class F>
bool AcceptedOrClearError(F&& read) {
  try {
    read();
    return true;
  } catch (const std::invalid_argument& e) {
    if (std::string(e.what()).empty()) std::abort();
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).empty()) std::abort();
  }
  return false;
}

}  // namespace dempref::fuzz
