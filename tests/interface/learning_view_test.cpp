// The "learned so far" panel's figures, from bus messages and an injected clock.

#include "interface/web/learning_view.hpp"

#include <gtest/gtest.h>

namespace dempref {
namespace {

dempref_lcm::worker_heartbeat_t Beat(const std::string& id, int64_t session, int64_t request) {
  dempref_lcm::worker_heartbeat_t b{};
  b.session_id = session;
  b.worker_id = id;
  b.host = "host-" + id;
  b.threads = 2;
  b.request_id = request;
  b.starts_in_progress = request >= 0 ? 2 : 0;
  b.status = request >= 0 ? "optimising" : "idle";
  return b;
}

dempref_lcm::session_status_t Status(int64_t session, int answers, double m) {
  dempref_lcm::session_status_t s{};
  s.session_id = session;
  s.query_index = answers;
  s.m_known = true;
  s.m = m;
  return s;
}

// After the last answer no sample set travels: the status's mean (the coordinator's own) is the
// newest, and an older one never replaces a newer.
TEST(LearningView, TheLatestMeanIsTheNewestOfStatusAndSampleSet) {
  LearningView v;
  Eigen::VectorXd mean;
  int64_t version = -7;
  EXPECT_FALSE(v.LatestMean(&mean, &version));
  Eigen::MatrixXd samples(2, 2);
  samples << 1.0, 0.0, 1.0, 0.0;
  v.OnSampleSet(5, 1, samples);
  ASSERT_TRUE(v.LatestMean(&mean, &version));
  EXPECT_EQ(version, 1);
  EXPECT_NEAR(mean[0], 1.0, 1e-12);
  dempref_lcm::session_status_t s = Status(5, 2, 0.5);
  s.posterior_version = 2;
  s.posterior_mean = {0.6, 0.8};
  v.OnStatus(s);
  ASSERT_TRUE(v.LatestMean(&mean, &version));
  EXPECT_EQ(version, 2);
  EXPECT_NEAR(mean[1], 0.8, 1e-12);
  s.posterior_version = 1;  // late, older
  s.posterior_mean = {0.0, 1.0};
  v.OnStatus(s);
  ASSERT_TRUE(v.LatestMean(&mean, &version));
  EXPECT_EQ(version, 2);
  EXPECT_NEAR(mean[0], 0.6, 1e-12);
  s.session_id = 9;  // another session's status is adopted afresh, not mixed in
  s.posterior_version = 0;
  s.posterior_mean = {1.0, 0.0};
  v.OnStatus(s);
  ASSERT_TRUE(v.LatestMean(&mean, &version));
  EXPECT_EQ(version, 0);
  EXPECT_NEAR(mean[0], 1.0, 1e-12);
}

TEST(LearningView, PosteriorMeanDirectionAndSpreadPerFeature) {
  LearningView v;
  Eigen::MatrixXd samples(4, 2);
  samples << 0.2, 0.1, 0.4, 0.1, 0.2, 0.3, 0.4, 0.3;  // mean (0.3, 0.2)
  v.OnSampleSet(5, 0, samples);
  v.OnSampleSet(5, 0, samples * 2.0);  // the same version again: kept as it was
  const nlohmann::json j = v.Json(0.0);
  ASSERT_EQ(j["posterior"].size(), 1u);
  const double n = std::hypot(0.3, 0.2);
  EXPECT_NEAR(j["posterior"][0]["mean"][0].get<double>(), 0.3 / n, 1e-12);
  EXPECT_NEAR(j["posterior"][0]["mean"][1].get<double>(), 0.2 / n, 1e-12);
  EXPECT_NEAR(j["posterior"][0]["sd"][0].get<double>(), std::sqrt(4 * 0.01 / 3), 1e-12);
  v.OnSampleSet(9, 0, samples);  // a new session starts the panel over
  EXPECT_EQ(v.Json(0.0)["posterior"].size(), 1u);
}

TEST(LearningView, MAfterEachAnswerAndTheWaitForEachQuery) {
  LearningView v;
  v.OnQuery(5, 0, 10'000'000);
  v.OnStatus(Status(5, 0, 0.5));
  v.OnAnswerSaved(0, 11'000'000);
  v.OnQuery(5, 1, 11'250'000);
  v.OnStatus(Status(5, 1, 0.75));
  v.OnStatus(Status(7, 1, -1.0));  // another session: adopted, so this session's figures go
  nlohmann::json j = v.Json(0.0);
  EXPECT_EQ(j["m"], nlohmann::json::parse(R"([{"answers": 1, "m": -1.0}])"));
  EXPECT_TRUE(j["latency"].empty());
  LearningView w;
  w.OnQuery(5, 0, 10'000'000);
  w.OnStatus(Status(5, 0, 0.5));
  w.OnAnswerSaved(0, 11'000'000);
  w.OnQuery(5, 1, 11'250'000);
  w.OnStatus(Status(5, 1, 0.75));
  j = w.Json(0.0);
  EXPECT_EQ(j["m"].size(), 2u);
  EXPECT_DOUBLE_EQ(j["m"][1]["m"].get<double>(), 0.75);
  ASSERT_EQ(j["latency"].size(), 1u);
  EXPECT_EQ(j["latency"][0]["query_id"], 1);
  EXPECT_DOUBLE_EQ(j["latency"][0]["seconds"].get<double>(), 0.25);
}

TEST(LearningView, WorkersBusyIdleAndLost) {
  LearningView v;
  v.OnQuery(5, 0, 0);
  v.OnHeartbeat(Beat("a", 5, 3), 10'000'000);
  v.OnHeartbeat(Beat("b", 0, -1), 11'000'000);  // not serving a session yet: shown
  v.OnHeartbeat(Beat("c", 6, -1), 11'000'000);  // another session's: not shown
  nlohmann::json workers = v.Json(12'000'000)["workers"];
  ASSERT_EQ(workers.size(), 2u);
  EXPECT_EQ(workers[0]["id"], "a");
  EXPECT_TRUE(workers[0]["busy"].get<bool>());
  EXPECT_EQ(workers[0]["starts_in_progress"], 2);
  EXPECT_FALSE(workers[1]["busy"].get<bool>());
  EXPECT_FALSE(workers[0]["lost"].get<bool>());
  EXPECT_EQ(workers[0]["heard_utime"], 10'000'000);
  workers = v.Json(10'000'000 +
                   static_cast<int64_t>((LearningView::kWorkerLostSeconds + 0.5) * 1e6))["workers"];
  EXPECT_TRUE(workers[0]["lost"].get<bool>());
  EXPECT_FALSE(workers[1]["lost"].get<bool>());
}

}  // namespace
}  // namespace dempref
