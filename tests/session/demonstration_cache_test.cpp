// SessionOptions::demonstration_cache: sessions that share a simulated demonstration make it once
// and learn exactly what they would have learned without the cache.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "session/session.hpp"

namespace dempref {
namespace {

namespace fs = std::filesystem;

// Lander: its demonstration is a multi-start optimisation that depends on the seed.
SessionOptions SmallLanderSession(std::uint64_t seed, const std::string& cache) {
  SessionOptions o;
  o.domain = "lander";
  o.num_queries = 1;
  o.num_options = 2;
  o.iterated_correction = false;
  o.sampler.num_samples = 1000;
  o.optimizer.num_starts = 1;
  o.optimizer.max_evaluations_per_start = 5;
  o.demonstrations.num_starts = 1;
  o.demonstrations.max_evaluations = 6;
  o.seed = seed;
  o.demonstration_cache = cache;
  return o;
}

struct Ran {
  std::vector<IterationRecord> records;
  Eigen::VectorXd demonstration_features;
};

Ran RunSession(const SessionOptions& o) {
  InProcessQueryGenerator generator;
  auto human = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
  Session session(o, &generator, human.get());
  session.Run();
  return {session.records(), session.demonstrations().at(0).features};
}

std::vector<fs::path> Entries(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path());
  return out;
}

class DemonstrationCache : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("dempref_demo_cache_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(DemonstrationCache, GivesTheSameSessionAsNoCacheAndIsReadBackByTheNextSession) {
  const Ran plain = RunSession(SmallLanderSession(4, ""));
  const Ran first = RunSession(SmallLanderSession(4, dir_.string()));
  ASSERT_EQ(first.records.size(), plain.records.size());
  EXPECT_EQ(first.demonstration_features, plain.demonstration_features);
  for (size_t i = 0; i < plain.records.size(); ++i) {
    EXPECT_EQ(first.records[i].m, plain.records[i].m);
    EXPECT_EQ(first.records[i].answer, plain.records[i].answer);
  }
  const auto entries = Entries(dir_);
  ASSERT_EQ(entries.size(), 1u);

  // The next session reads the entry instead of optimising again: what the file says is used.
  nlohmann::json stored = nlohmann::json::parse(std::ifstream(entries[0]));
  stored["demonstration"]["features"] = {-1.0, 2.0, -3.0, -4.0};
  std::ofstream(entries[0]) << stored.dump();
  const Ran second = RunSession(SmallLanderSession(4, dir_.string()));
  EXPECT_EQ(second.demonstration_features, Eigen::Vector4d(-1.0, 2.0, -3.0, -4.0));

  // Another seed is another demonstration: a second entry.
  RunSession(SmallLanderSession(5, dir_.string()));
  EXPECT_EQ(Entries(dir_).size(), 2u);
}

TEST_F(DemonstrationCache, ADamagedEntryIsMadeAgain) {
  const Ran first = RunSession(SmallLanderSession(6, dir_.string()));
  const auto entries = Entries(dir_);
  ASSERT_EQ(entries.size(), 1u);
  std::ofstream(entries[0], std::ios::trunc) << "{\"key\": ";  // cut short
  const Ran again = RunSession(SmallLanderSession(6, dir_.string()));
  EXPECT_EQ(again.demonstration_features, first.demonstration_features);
  EXPECT_EQ(again.records.back().m, first.records.back().m);
  EXPECT_NO_THROW(nlohmann::json::parse(std::ifstream(entries[0])));
}

}  // namespace
}  // namespace dempref
