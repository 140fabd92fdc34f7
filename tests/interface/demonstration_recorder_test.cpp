// The demonstration view's domain work without a browser: live takes stepped by an injected clock,
// retries, what is kept and written, Fetch's chunk editor, and refused input.

#include "interface/web/demonstration_recorder.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "../error_of.hpp"
#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {

namespace fs = std::filesystem;

class DemonstrationRecorderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("demo_recorder_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  DemonstrationRecorderOptions Options(const std::string& domain) const {
    return {domain, nlohmann::json::object(), (dir_ / "demos.json").string(),
            (dir_ / "demos.json.takes.json").string()};
  }
  static std::string Input(int64_t take, double a, double b) {
    return nlohmann::json{{"take", take}, {"input", {a, b}}}.dump();
  }
  // Runs the live take to its end a frame at a time from `now`, as the server's loop does; the
  // time it ended.
  static double AdvanceToTheEnd(DemonstrationRecorder& r, double now) {
    while (r.recording()) r.Advance(now += r.frame_seconds());
    return now;
  }
  fs::path dir_;
};

TEST_F(DemonstrationRecorderTest, ADriverTakeStepsAtTheControlRateAndIsTheDomainsRollout) {
  DemonstrationRecorder r(Options("driver"));
  EXPECT_EQ(r.mode(), DemonstrationRecorder::Mode::kLive);
  EXPECT_DOUBLE_EQ(r.frame_seconds(), 0.1);
  const DemoReply started = r.Start(100.0);
  ASSERT_EQ(started.http_status, 200) << started.body.dump();
  const int64_t take = started.body["take"];
  EXPECT_FALSE(r.Advance(100.05));  // half a step: nothing due yet
  ASSERT_EQ(r.Input(Input(take, 0.5, 1.0)).http_status, 200);
  EXPECT_TRUE(r.Advance(100.25));  // steps 1 and 2 with (0.5, 1)
  EXPECT_EQ(r.StateJson()["frame"], 2);
  ASSERT_EQ(r.Input(Input(take, -1.0, 0.0)).http_status, 200);
  AdvanceToTheEnd(r, 100.25);  // the rest, with (-1, 0)

  Eigen::VectorXd controls(100);
  for (int k = 0; k < 50; ++k) controls.segment<2>(2 * k) = Eigen::Vector2d(-1.0, 0.0);
  controls.segment<2>(0) = controls.segment<2>(2) = Eigen::Vector2d(0.5, 1.0);
  const nlohmann::json state = r.StateJson();
  ASSERT_EQ(state["takes"].size(), 1u);
  EXPECT_EQ(VectorFromJson(state["takes"][0]["controls"], "controls"), controls);
  // The features are the domain's own, recomputed from the recorded controls.
  const Domain& d = r.domain();
  auto ws = d.MakeWorkspace();
  const Trajectory again = d.Rollout(*ws, d.DefaultScenario(), controls);
  EXPECT_EQ(VectorFromJson(state["takes"][0]["features"], "features"), again.features);
  EXPECT_EQ(r.demonstration_options()["steps"], 50);

  // Finished takes are on disk before anyone keeps them.
  const nlohmann::json takes = ReadJsonFile(dir_ / "demos.json.takes.json");
  EXPECT_EQ(takes["takes"].size(), 1u);
  EXPECT_FALSE(fs::exists(dir_ / "demos.json"));
}

TEST_F(DemonstrationRecorderTest, AStarvedServerSlowsATakeDownInsteadOfSteppingItUnseen) {
  DemonstrationRecorder r(Options("driver"));  // 50 frames of 0.1 s
  const int64_t take = r.Start(0.0).body["take"];
  ASSERT_EQ(r.Input(Input(take, 1.0, 0.0)).http_status, 200);
  // A minute without being scheduled, far past the take's 5 s: it goes on, a catch-up further.
  EXPECT_TRUE(r.Advance(60.0));
  EXPECT_TRUE(r.recording());
  const int caught_up = static_cast<int>(DemonstrationRecorder::kMaxCatchUpSeconds / 0.1);
  EXPECT_EQ(r.StateJson()["frame"], caught_up);
  // Its clock paused there: the next frame falls due a frame time later, not at once.
  EXPECT_FALSE(r.Advance(60.05));
  EXPECT_TRUE(r.Advance(60.15));
  EXPECT_EQ(r.StateJson()["frame"], caught_up + 1);
  // The person still steers what follows.
  ASSERT_EQ(r.Input(Input(take, -1.0, 0.0)).http_status, 200);
  AdvanceToTheEnd(r, 60.15);
  Eigen::VectorXd controls(100);
  for (int k = 0; k < 50; ++k)
    controls.segment<2>(2 * k) = Eigen::Vector2d(k <= caught_up ? 1.0 : -1.0, 0.0);
  const nlohmann::json state = r.StateJson();
  EXPECT_EQ(VectorFromJson(state["takes"][0]["controls"], "controls"), controls);
  // The take's length is the time it ran, not the time the server was away.
  EXPECT_NEAR(state["takes"][0]["seconds"].get<double>(), 5.0, 0.15);
}

TEST_F(DemonstrationRecorderTest, RetryKeepAndFinishWriteTheDemonstrationsFileTheSessionLoads) {
  DemonstrationRecorder r(Options("driver"));
  EXPECT_EQ(r.Finish().http_status, 409);  // nothing kept yet
  const int64_t first = r.Start(0.0).body["take"];
  EXPECT_EQ(r.Start(0.0).http_status, 409);                                    // one take at a time
  EXPECT_EQ(r.Keep(nlohmann::json{{"take", first}}.dump()).http_status, 409);  // still recording
  AdvanceToTheEnd(r, 0.0);
  const int64_t second = r.Start(20.0).body["take"];  // a retry
  EXPECT_NE(second, first);
  ASSERT_EQ(r.Input(Input(second, 0.0, 1.0)).http_status, 200);
  AdvanceToTheEnd(r, 20.0);
  ASSERT_EQ(r.Keep(nlohmann::json{{"take", second}}.dump()).http_status, 200);
  ASSERT_EQ(r.Keep(nlohmann::json{{"take", second}}.dump()).http_status, 200);  // harmless twice
  EXPECT_EQ(r.Keep(nlohmann::json{{"take", 99}}.dump()).http_status, 404);
  ASSERT_EQ(r.Finish().http_status, 200);
  EXPECT_EQ(r.Start(40.0).http_status, 409);

  const DemonstrationSet set = LoadDemonstrations((dir_ / "demos.json").string());
  EXPECT_EQ(set.domain, "driver");
  EXPECT_EQ(set.domain_options, r.demonstration_options());
  ASSERT_EQ(set.demonstrations.size(), 1u);
  EXPECT_EQ(set.demonstrations[0].features, r.Kept()[0].features);
  EXPECT_EQ(ReadJsonFile(dir_ / "demos.json.takes.json")["takes"].size(), 2u);

  // A restart (the process, not the page) keeps what was kept.
  DemonstrationRecorder again(Options("driver"));
  ASSERT_EQ(again.Kept().size(), 1u);
  EXPECT_EQ(again.Kept()[0].controls, set.demonstrations[0].controls);
}

TEST_F(DemonstrationRecorderTest, ALanderChunkHoldsTheKeysHeldAtItsStart) {
  DemonstrationRecorder r(Options("lander"));
  EXPECT_EQ(r.frames_per_control(), 15);
  EXPECT_DOUBLE_EQ(r.frame_seconds(), 1.0 / 50);
  const int64_t take = r.Start(0.0).body["take"];
  ASSERT_EQ(r.Input(Input(take, 1.0, 0.0)).http_status, 200);
  r.Advance(0.021);  // frame 1: chunk 0 is fixed to the main engine
  ASSERT_EQ(r.Input(Input(take, -1.0, 1.0)).http_status, 200);
  r.Advance(0.2);  // still chunk 0
  const nlohmann::json mid = r.StateJson()["takes"][0]["controls"];
  EXPECT_EQ(mid[0], 1.0);
  EXPECT_EQ(mid[2], -1.0);  // chunk 1 at rest until it starts
  AdvanceToTheEnd(r, 0.2);
  const nlohmann::json done = r.StateJson()["takes"][0]["controls"];
  EXPECT_EQ(done[2], -1.0);
  EXPECT_EQ(done[3], 1.0);
}

TEST_F(DemonstrationRecorderTest, FetchIsTaughtByEditingItsChunks) {
  DemonstrationRecorder r(Options("fetch"));
  EXPECT_EQ(r.mode(), DemonstrationRecorder::Mode::kChunks);
  EXPECT_EQ(r.Start(0.0).http_status, 409);
  nlohmann::json controls = nlohmann::json::array();
  for (int i = 0; i < r.domain().ControlDim(); ++i) controls.push_back(i % 7 == 0 ? 0.5 : 0.0);
  const DemoReply a = r.Preview(nlohmann::json{{"controls", controls}}.dump());
  ASSERT_EQ(a.http_status, 200) << a.body.dump();
  controls[1] = -0.5;
  const DemoReply b = r.Preview(nlohmann::json{{"controls", controls}}.dump());
  EXPECT_EQ(b.body["take"], a.body["take"]);  // an edit of the same draft
  EXPECT_NE(b.body["features"], a.body["features"]);
  EXPECT_TRUE(r.viewer().contains("domain"));
  ASSERT_EQ(r.Keep(nlohmann::json{{"take", b.body["take"]}}.dump()).http_status, 200);
  const DemoReply c = r.Preview(nlohmann::json{{"controls", controls}}.dump());
  EXPECT_NE(c.body["take"], b.body["take"]);  // the kept one stays as it was
}

TEST_F(DemonstrationRecorderTest, BadInputIsRefusedWithWhatWasWrong) {
  DemonstrationRecorder r(Options("driver"));
  const int64_t take = r.Start(0.0).body["take"];
  const auto error = [&](const std::string& body) {
    const DemoReply reply = r.Input(body);
    EXPECT_GE(reply.http_status, 400) << body;
    return reply.body.value("error", std::string());
  };
  EXPECT_NE(error("{").find("malformed JSON"), std::string::npos);
  EXPECT_NE(error("[1]").find("must be a JSON object"), std::string::npos);
  EXPECT_NE(error(R"({"take": 1, "input": [0, 0], "speed": 3})").find("unknown field \"speed\""),
            std::string::npos);
  EXPECT_NE(error(R"({"input": [0, 0]})").find("\"take\""), std::string::npos);
  EXPECT_NE(error(Input(take, 2.0, 0.0)).find("\"input\"[0] is 2.0"), std::string::npos);
  EXPECT_NE(error(R"({"take": 1, "input": [0]})").find("array of 2 numbers"), std::string::npos);
  EXPECT_NE(error(R"({"take": 1, "input": [0, "x"]})").find("\"input\"[1]"), std::string::npos);
  EXPECT_NE(error(Input(take + 5, 0.0, 0.0)).find("is not recording"), std::string::npos);
  EXPECT_NE(r.Preview(R"({"controls": []})").body["error"].get<std::string>().find("recorded live"),
            std::string::npos);
  // None of it reached the take.
  AdvanceToTheEnd(r, 0.0);
  EXPECT_EQ(VectorFromJson(r.StateJson()["takes"][0]["controls"], "c"), Eigen::VectorXd::Zero(100));

  DemonstrationRecorderOptions bad = Options("driver");
  bad.takes_path = bad.demonstrations_path;
  EXPECT_NE(testing::ErrorOf([&] { DemonstrationRecorder x(bad); }).find("must differ"),
            std::string::npos);
  EXPECT_NE(testing::ErrorOf([&] { DemonstrationRecorder x(Options("nope")); }).find("nope"),
            std::string::npos);
}

}  // namespace
}  // namespace dempref
