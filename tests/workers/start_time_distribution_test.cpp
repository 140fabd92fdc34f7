// The SIMULATED workers' start times: fixed or drawn from the measured file, the same draws for the
// same seed whatever the order, and every wrong file refused with a message naming file and field.

#include "workers/start_time_distribution.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <string>

#include "../error_of.hpp"

namespace dempref {
namespace {

using testing::ErrorOf;

std::string WriteFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

const char kGood[] = R"({"format": "dempref-start-times-1",
  "measured": {"when": "today", "how": "by hand"},
  "domains": {
    "driver": {"config": "configs/driver.json", "clock": "thread_cpu", "starts": 3,
               "seconds": [0.01, 0.02, 0.04]},
    "fetch": {"clock": "thread_cpu", "seconds": [0.5]}}})";

TEST(StartTimeDistribution, ANumberIsAFixedTime) {
  const auto d = StartTimeDistribution::Parse("0.25", "/nonexistent");
  for (int k = 0; k < 10; ++k) EXPECT_EQ(d.Draw(7, 3, k), 0.25);
  EXPECT_EQ(d.mean(), 0.25);
  EXPECT_NE(ErrorOf([] { StartTimeDistribution::Parse("-1", ""); }).find("[0, 3600]"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] { StartTimeDistribution::Fixed(std::nan("")); }).find("[0, 3600]"),
            std::string::npos);
}

TEST(StartTimeDistribution, DrawsFromTheMeasuredTimesOfTheDomainTheSameForTheSameSeed) {
  const std::string path = WriteFile("times_good.json", kGood);
  const auto d = StartTimeDistribution::Parse("driver", path);
  const auto again = StartTimeDistribution::Parse(path + ":driver", "/nonexistent");
  const std::set<double> measured{0.01, 0.02, 0.04};
  std::set<double> seen;
  int differ = 0;
  for (int k = 0; k < 200; ++k) {
    const double t = d.Draw(11, 5, k);
    EXPECT_EQ(measured.count(t), 1U) << t;
    seen.insert(t);
    // A function of (seed, request, start) only: the same from another instance, in any order.
    EXPECT_EQ(again.Draw(11, 5, k), t);
    if (d.Draw(12, 5, k) != t) ++differ;
  }
  EXPECT_EQ(seen, measured);  // every measured time comes up
  EXPECT_GT(differ, 0);       // another seed draws otherwise
  EXPECT_NEAR(d.mean(), 0.07 / 3, 1e-15);
  EXPECT_EQ(StartTimeDistribution::Parse("fetch", path).Draw(1, 1, 1), 0.5);
}

TEST(StartTimeDistribution, TheRepositorysMeasuredFileHasEveryDomain) {
  const auto times = ReadStartTimesFile(DefaultStartTimesPath());
  for (const char* domain : {"driver", "lander", "fetch"}) {
    ASSERT_EQ(times.count(domain), 1U) << domain;
    EXPECT_GE(times.at(domain).size(), 10U) << domain;
    for (double s : times.at(domain)) EXPECT_GT(s, 0.0) << domain;
  }
}

TEST(StartTimeDistribution, ABadFileIsRefusedNamingTheFileAndTheField) {
  struct Case {
    const char* name;
    std::string text;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"not_json.json", "{", "not JSON"},
      {"format.json", R"({"format": "x", "measured": {}, "domains": {"driver": {}}})",
       "format must be"},
      {"unknown_top.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {}, "extra": 1})",
       "unknown key \"extra\""},
      {"no_domains.json", R"({"format": "dempref-start-times-1", "measured": {}})",
       "missing key \"domains\""},
      {"unknown_key.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
          {"clock": "thread_cpu", "seconds": [1], "secs": 2}}})",
       "domains.driver: unknown key \"secs\""},
      {"bad_time.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
          {"clock": "thread_cpu", "seconds": [0.1, -2]}}})",
       "domains.driver.seconds[1] must be a number in [0, 3600], got -2"},
      {"text_time.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
          {"clock": "thread_cpu", "seconds": ["0.1"]}}})",
       "domains.driver.seconds[0] must be a number"},
      {"empty.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
          {"clock": "thread_cpu", "seconds": []}}})",
       "domains.driver.seconds must be a non-empty array"},
      {"wall.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
          {"clock": "wall", "seconds": [1]}}})",
       "domains.driver.clock must be \"thread_cpu\""},
      {"count.json",
       R"({"format": "dempref-start-times-1", "measured": {}, "domains": {"driver":
          {"clock": "thread_cpu", "starts": 2, "seconds": [1]}}})",
       "domains.driver.starts must be the number of seconds (1)"},
  };
  for (const Case& c : cases) {
    const std::string path = WriteFile(c.name, c.text);
    const std::string error = ErrorOf([&] { StartTimeDistribution::Parse("driver", path); });
    EXPECT_NE(error.find(path), std::string::npos) << c.name << ": " << error;
    EXPECT_NE(error.find(c.expected), std::string::npos) << c.name << ": " << error;
  }
  const std::string good = WriteFile("times_good2.json", kGood);
  const std::string unknown = ErrorOf([&] { StartTimeDistribution::Parse("lander", good); });
  EXPECT_NE(unknown.find("no measured start times of domain \"lander\" (domains: driver, fetch)"),
            std::string::npos)
      << unknown;
  const std::string missing =
      ErrorOf([] { StartTimeDistribution::Parse("/nonexistent/times.json:driver", ""); });
  EXPECT_NE(missing.find("/nonexistent/times.json: cannot be read"), std::string::npos) << missing;
}

}  // namespace
}  // namespace dempref
