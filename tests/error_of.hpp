#pragma once
// The message of the exception f() throws, or "" when it throws none: what the input-checking
// tests compare against the error text they expect.

#include <exception>
#include <functional>
#include <string>

namespace dempref::testing {

inline std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

}  // namespace dempref::testing
