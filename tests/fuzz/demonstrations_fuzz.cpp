// libFuzzer target: a demonstrations file (session demonstrations_path), read as a session reads
// it: the file, then its domain made with the file's options (Driver and Lander; Fetch loads a
// MuJoCo model per input, too slow to fuzz), then every demonstration checked against it.
#include <cstdlib>

#include "domains/trajectory_io.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const auto json = dempref::fuzz::ParseJson(data, size);
  if (!json) return 0;
  dempref::DemonstrationSet set;
  if (!dempref::fuzz::AcceptedOrClearError(
          [&] { set = dempref::DemonstrationsFromJson(*json, "demos.json"); }))
    return 0;
  if (set.domain != "driver" && set.domain != "lander") return 0;
  dempref::fuzz::AcceptedOrClearError([&] {
    dempref::CheckDomainOptions(set.domain, set.domain_options, "demos.json.domain_options");
    const auto domain = dempref::MakeDomain(set.domain, set.domain_options);
    for (std::size_t i = 0; i < set.demonstrations.size(); ++i)
      dempref::ValidateTrajectory(*domain, set.demonstrations[i], "demos.json.demonstrations");
  });
  return 0;
}
