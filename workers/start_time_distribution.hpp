#pragma once
// How long a SIMULATED start takes (dempref-worker --simulate-start-seconds): a fixed time, or a
// draw from the measured per-start times of a domain (configs/start_times.json: thread CPU seconds
// of real starts at configs/DOMAIN.json's budgets). Only the scaling measurements use it
// (docs/scaling.md); a simulated start computes nothing.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace dempref {

class StartTimeDistribution {
 public:
  // Every start takes `seconds` (in [0, 3600]); throws std::invalid_argument otherwise.
  static StartTimeDistribution Fixed(double seconds);
  // Draws from `seconds` (measured start times, each in [0, 3600], at least one); `name` says
  // where they come from, for logs. Throws std::invalid_argument for an empty or bad list.
  static StartTimeDistribution Measured(std::string name, std::vector<double> seconds);
  // The argument of --simulate-start-seconds: a number ("0.05": every start that long), or a
  // domain name of the measured-times file at `times_path` ("driver"), or "FILE:DOMAIN" (that
  // domain of another file). Throws std::invalid_argument naming the file and the field that is
  // wrong (a missing file, bad JSON, an unknown key, a bad time, an unknown domain).
  static StartTimeDistribution Parse(const std::string& spec, const std::string& times_path);

  // The time of start `start` of request `request_id` for a worker seeded with `seed`: a function
  // of the three only, so a rerun with the same seed draws the same times whatever the order the
  // starts are granted in.
  double Draw(std::uint64_t seed, std::int64_t request_id, int start) const;
  double mean() const;
  const std::string& name() const { return name_; }
  const std::vector<double>& seconds() const { return seconds_; }

 private:
  StartTimeDistribution(std::string name, std::vector<double> seconds);
  std::string name_;
  std::vector<double> seconds_;  // one value: fixed; more: drawn uniformly among them
};

// The measured-times file: {"format": "dempref-start-times-1", "measured": {...how, when,
// where...}, "domains": {"driver": {"config", "clock", "starts", "seconds": [...]}, ...}}.
// Returns domain -> seconds; throws std::invalid_argument naming the file and the field.
std::map<std::string, std::vector<double>> ReadStartTimesFile(const std::string& path);

// The repository's measured-times file (configs/start_times.json of the source tree).
std::string DefaultStartTimesPath();

}  // namespace dempref
