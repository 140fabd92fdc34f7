#pragma once
// Reading one option out of a JSON options object, with errors that name the options and the key.

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace dempref {

class JsonOption {
 public:
  // `owner` names the options in messages ("session", "optimizer options").
  JsonOption(const std::string& owner, const std::string& key, const nlohmann::json& value)
      : where_(owner + ": \"" + key + "\""), value_(value) {}

  long long Integer() const {
    if (!value_.is_number_integer()) throw Error("must be an integer");
    return value_.get<long long>();
  }
  double Number() const {
    if (!value_.is_number()) throw Error("must be a number");
    return value_.get<double>();
  }
  bool Flag() const {
    if (!value_.is_boolean()) throw Error("must be true or false");
    return value_.get<bool>();
  }
  std::string Text() const {
    if (!value_.is_string()) throw Error("must be a string");
    return value_.get<std::string>();
  }
  std::invalid_argument Error(const std::string& what) const { return std::invalid_argument(where_ + " " + what); }

 private:
  std::string where_;
  const nlohmann::json& value_;
};

}  // namespace dempref
