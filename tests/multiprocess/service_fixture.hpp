#pragma once
// Shared pieces of the multiprocess tests: paths of the built services, small session configs, the
// in-process reference run a distributed session must reproduce (the re-exec into a network
// namespace is ../netns_reexec.hpp).

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "../netns_reexec.hpp"
#include "bus/net_policy.hpp"
#include "process.hpp"
#include "session/session.hpp"

namespace dempref::testing {

inline const std::string kCoordinator = DEMPREF_COORDINATOR_BIN;
inline const std::string kWorker = DEMPREF_WORKER_BIN;
inline const std::string kHuman = DEMPREF_HUMAN_BIN;
inline const std::string kTerminal = DEMPREF_TERMINAL_BIN;
inline const std::string kInject = DEMPREF_INJECT_BIN;
inline const std::string kLogPlayer = DEMPREF_LCM_LOGPLAYER;
inline const std::string kSource = DEMPREF_SOURCE_DIR;
inline const std::string kBuild = DEMPREF_BINARY_DIR;
inline const std::string kUdpm = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";

// A short Driver session: small sample counts keep each test to seconds on 2 cores.
inline nlohmann::json SessionConfig(int queries, int samples, int starts, int evaluations = 40,
                                    int seed = 3) {
  return {{"domain", "driver"},
          {"num_queries", queries},
          {"sampler", {{"num_samples", samples}, {"burn_in", 500}}},
          {"optimizer", {{"num_starts", starts}, {"max_evaluations_per_start", evaluations}}},
          {"seed", seed}};
}

inline std::string WriteConfig(const std::string& dir, const nlohmann::json& config) {
  const std::string path = dir + "/session.json";
  WriteText(path, config.dump(1));
  return path;
}

// m per iteration of the same session run in this process (in-process optimisation, optimal
// person): a distributed run with the same seed must give exactly these, since every start is a
// function of (seed, k) only.
inline std::vector<double> ReferenceM(const nlohmann::json& config) {
  const SessionOptions options = SessionOptions::FromJson(config);
  InProcessQueryGenerator generator;
  auto person = MakeSimulatedAnswerSource(options, DefaultTrueWeight(options.domain));
  Session session(options, &generator, person.get());
  session.Run();
  std::vector<double> m;
  for (const auto& r : session.records()) m.push_back(r.m);
  return m;
}

inline void ExpectSameAsReference(const nlohmann::json& result, const nlohmann::json& config) {
  const std::vector<double> want = ReferenceM(config);
  const auto& records = result.at("records");
  ASSERT_EQ(records.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_NEAR(records[i].at("m").get<double>(), want[i], 1e-12) << "iteration " << i;
  }
}

// The result file of a coordinator that completed every query, m rising overall.
inline void ExpectCompleted(const nlohmann::json& result, int queries) {
  EXPECT_TRUE(result.at("completed").get<bool>()) << result.value("error", "");
  const auto& records = result.at("records");
  ASSERT_EQ(records.size(), static_cast<std::size_t>(queries + 1));
  EXPECT_GT(records.back().at("m").get<double>(), records.front().at("m").get<double>());
  for (std::size_t i = 1; i < records.size(); ++i) EXPECT_FALSE(records[i].at("answer").empty());
}

inline std::vector<std::string> Args(std::initializer_list<std::string> list) { return list; }

#define DEMPREF_REQUIRE_NETNS()                                                        \
  if (!::dempref::bus::InPrivateNetns())                                               \
  GTEST_SKIP() << "not inside a private network namespace (cannot unshare here): the " \
                  "multiprocess tests need one for udpm"

}  // namespace dempref::testing
