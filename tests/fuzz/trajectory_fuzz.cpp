// libFuzzer target: one trajectory (an incumbent, a query's option on the web page, a
// demonstration), read and then checked against Driver's shapes as a reader of it does.
#include <cstdlib>

#include "domains/trajectory_io.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  static const auto driver = dempref::MakeDomain("driver");
  const auto json = dempref::fuzz::ParseJson(data, size);
  if (!json) return 0;
  dempref::Trajectory t;
  if (!dempref::fuzz::AcceptedOrClearError([&] { t = dempref::TrajectoryFromJson(*json, "fuzz"); }))
    return 0;
  if (!dempref::fuzz::AcceptedOrClearError(
          [&] { dempref::ValidateTrajectory(*driver, t, "fuzz"); }))
    return 0;
  // What ValidateTrajectory passes, a rollout can take.
  if (t.controls.size() != driver->ControlDim() || !t.controls.allFinite()) std::abort();
  return 0;
}
