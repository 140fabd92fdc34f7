#include "workers/start_time_distribution.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>

#include "common/json_option.hpp"

namespace dempref {
namespace {

constexpr double kMaxSeconds = 3600.0;
constexpr char kFormat[] = "dempref-start-times-1";

// SplitMix64's finaliser: a well-mixed 64-bit value of its input.
std::uint64_t Mix(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

bool IsTime(const nlohmann::json& v) {
  if (!v.is_number()) return false;
  const double s = v.get<double>();
  return std::isfinite(s) && s >= 0.0 && s <= kMaxSeconds;
}

// Unknown keys are errors, as everywhere in this project's files.
void ExpectKeys(const nlohmann::json& object, const std::string& where,
                const std::set<std::string>& allowed, const std::set<std::string>& required) {
  ExpectJsonObject(object, where);
  for (const auto& [key, value] : object.items()) {
    if (allowed.count(key) == 0) {
      std::string valid;
      for (const std::string& a : allowed) valid += (valid.empty() ? "" : ", ") + a;
      throw std::invalid_argument(
          fmt::format("{}: unknown key \"{}\" (valid keys: {})", where, key, valid));
    }
  }
  for (const std::string& r : required) {
    if (!object.contains(r)) throw std::invalid_argument(where + ": missing key \"" + r + "\"");
  }
}

}  // namespace

StartTimeDistribution::StartTimeDistribution(std::string name, std::vector<double> seconds)
    : name_(std::move(name)), seconds_(std::move(seconds)) {}

StartTimeDistribution StartTimeDistribution::Fixed(double seconds) {
  if (!(std::isfinite(seconds) && seconds >= 0.0 && seconds <= kMaxSeconds)) {
    throw std::invalid_argument(
        fmt::format("a simulated start time must be in [0, {}] seconds, got {}", kMaxSeconds,
                    ShortestNumber(seconds)));
  }
  return StartTimeDistribution(fmt::format("fixed {} s", ShortestNumber(seconds)), {seconds});
}

StartTimeDistribution StartTimeDistribution::Measured(std::string name,
                                                      std::vector<double> seconds) {
  if (seconds.empty()) throw std::invalid_argument(name + ": no start times");
  for (std::size_t i = 0; i < seconds.size(); ++i) {
    if (!(std::isfinite(seconds[i]) && seconds[i] >= 0.0 && seconds[i] <= kMaxSeconds)) {
      throw std::invalid_argument(fmt::format("{}[{}] must be in [0, {}] seconds, got {}", name, i,
                                              kMaxSeconds, ShortestNumber(seconds[i])));
    }
  }
  return StartTimeDistribution(std::move(name), std::move(seconds));
}

StartTimeDistribution StartTimeDistribution::Parse(const std::string& spec,
                                                   const std::string& times_path) {
  if (spec.empty()) throw std::invalid_argument("--simulate-start-seconds: empty");
  // A number: every start that long.
  std::size_t used = 0;
  double seconds = 0.0;
  bool is_number = false;
  try {
    seconds = std::stod(spec, &used);
    is_number = used == spec.size();
  } catch (const std::exception&) {
    is_number = false;
  }
  if (is_number) return Fixed(seconds);
  std::string path = times_path, domain = spec;
  if (const auto colon = spec.rfind(':'); colon != std::string::npos) {
    path = spec.substr(0, colon);
    domain = spec.substr(colon + 1);
  }
  const auto domains = ReadStartTimesFile(path);
  const auto it = domains.find(domain);
  if (it == domains.end()) {
    std::string known;
    for (const auto& [name, unused] : domains) known += (known.empty() ? "" : ", ") + name;
    throw std::invalid_argument(fmt::format(
        "{}: no measured start times of domain \"{}\" (domains: {})", path, domain, known));
  }
  return Measured(fmt::format("{} starts measured in {}", domain, path), it->second);
}

double StartTimeDistribution::Draw(std::uint64_t seed, std::int64_t request_id, int start) const {
  if (seconds_.size() == 1) return seconds_.front();
  const std::uint64_t h = Mix(Mix(Mix(seed) ^ static_cast<std::uint64_t>(request_id)) ^
                              static_cast<std::uint32_t>(start));
  return seconds_[h % seconds_.size()];
}

double StartTimeDistribution::mean() const {
  return std::accumulate(seconds_.begin(), seconds_.end(), 0.0) /
         static_cast<double>(seconds_.size());
}

std::map<std::string, std::vector<double>> ReadStartTimesFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot be read (measured start times)");
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text.str());
  } catch (const std::exception& e) {
    throw std::invalid_argument(path + ": not JSON: " + e.what());
  }
  ExpectKeys(doc, path, {"format", "measured", "domains"}, {"format", "measured", "domains"});
  if (doc["format"] != kFormat) {
    throw std::invalid_argument(fmt::format("{}: format must be \"{}\", got {}", path, kFormat,
                                            JsonWritten(doc["format"])));
  }
  ExpectJsonObject(doc["measured"], path + ": measured");
  const nlohmann::json& domains = ExpectJsonObject(doc["domains"], path + ": domains");
  if (domains.empty()) throw std::invalid_argument(path + ": domains is empty");
  std::map<std::string, std::vector<double>> out;
  for (const auto& [name, entry] : domains.items()) {
    const std::string where = path + ": domains." + name;
    ExpectKeys(entry, where, {"config", "clock", "starts", "seconds", "mean", "p50", "p95"},
               {"clock", "seconds"});
    if (entry["clock"] != "thread_cpu") {
      throw std::invalid_argument(fmt::format("{}.clock must be \"thread_cpu\", got {}", where,
                                              JsonWritten(entry["clock"])));
    }
    const nlohmann::json& seconds = entry["seconds"];
    if (!seconds.is_array() || seconds.empty()) {
      throw std::invalid_argument(where + ".seconds must be a non-empty array of seconds, got " +
                                  JsonWritten(seconds));
    }
    std::vector<double> values;
    for (std::size_t i = 0; i < seconds.size(); ++i) {
      if (!IsTime(seconds[i])) {
        throw std::invalid_argument(
            fmt::format("{}.seconds[{}] must be a number in [0, {}], got {}", where, i, kMaxSeconds,
                        JsonWritten(seconds[i])));
      }
      values.push_back(seconds[i].get<double>());
    }
    if (entry.contains("starts") &&
        !(entry["starts"].is_number_integer() &&
          entry["starts"].get<int64_t>() == static_cast<int64_t>(values.size()))) {
      throw std::invalid_argument(
          fmt::format("{}.starts must be the number of seconds ({}), got {}", where, values.size(),
                      JsonWritten(entry["starts"])));
    }
    out[name] = std::move(values);
  }
  return out;
}

std::string DefaultStartTimesPath() { return DEMPREF_START_TIMES_FILE; }

}  // namespace dempref
