#include "domains/trajectory_io.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace dempref {
namespace {

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid())))
      .string();
}

TEST(TrajectoryIo, DemonstrationsRoundTripThroughAFile) {
  const auto domain = MakeDomain("driver", {{"steps", 50}, {"store_initial_state", false}});
  auto ws = domain->MakeWorkspace();
  const Trajectory t =
      domain->Rollout(*ws, domain->DefaultScenario(), Eigen::VectorXd::Constant(100, 0.3));
  const std::string path = TempPath("demos.json");
  SaveDemonstrations(path, {"driver", domain->Options(), {t, t}});
  const DemonstrationSet back = LoadDemonstrations(path);
  EXPECT_EQ(back.domain, "driver");
  EXPECT_EQ(back.domain_options, domain->Options());
  ASSERT_EQ(back.demonstrations.size(), 2u);
  EXPECT_EQ(back.demonstrations[1].controls, t.controls);
  EXPECT_EQ(back.demonstrations[1].features, t.features);
  EXPECT_EQ(back.demonstrations[1].states, t.states);
  EXPECT_EQ(back.demonstrations[1].scenario, t.scenario);
  std::filesystem::remove(path);
}

TEST(TrajectoryIo, BadFilesGiveErrorsThatSayWhereAndWhat) {
  const std::string path = TempPath("bad.json");
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    std::ofstream(path, std::ios::trunc) << text;
    try {
      LoadDemonstrations(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("{not json", "invalid JSON");
  expect_error(R"({"domain": "driver"})", "demonstrations");
  expect_error(R"({"domain": "driver", "demonstrations": [{"domain": "driver"}]})",
               "demonstrations[0]");
  expect_error(
      R"({"domain": "driver", "demonstrations": [{"domain": "driver", "controls": [1, "x"]}]})",
      "controls[1]");
  expect_error(
      R"({"domain": "driver", "demonstrations": [{"domain": "driver", "controls": [1], "states": [[1, 2], [3]]}]})",
      "states[1]");
  // Unknown keys are refused, named, with the valid ones listed (a typo is not silently dropped).
  expect_error(
      R"({"domain": "driver", "demonstrations": [{"domain": "driver", "controls": [1], "featurs": [1]}]})",
      "demonstrations[0]: unknown key \"featurs\", did you mean \"features\"?");
  expect_error(R"({"domain": "driver", "demos": [], "demonstrations": []})",
               "unknown key \"demos\"");
  EXPECT_THROW(LoadDemonstrations(TempPath("missing.json")), std::runtime_error);
  std::filesystem::remove(path);
}

TEST(TrajectoryIo, TrajectoryKeysAreCheckedAndWhatEvaluateAddsIsAccepted) {
  const nlohmann::json t = {{"domain", "driver"}, {"controls", {0.5}}};
  nlohmann::json with_viewer = t;
  with_viewer["feature_names"] = {"a"};
  with_viewer["viewer"] = nlohmann::json::object();
  EXPECT_EQ(TrajectoryFromJson(with_viewer, "x").controls.size(), 1);
  nlohmann::json typo = t;
  typo["scenarioo"] = {1.0};
  try {
    TrajectoryFromJson(typo, "option 2");
    ADD_FAILURE() << "accepted an unknown key";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "option 2: unknown key \"scenarioo\", did you mean \"scenario\"? (valid keys: "
              "domain, scenario, controls, states, features, feature_names, viewer)");
  }
}

TEST(TrajectoryIo, ValidationChecksSizesAgainstTheDomain) {
  const auto domain = MakeDomain("driver");
  auto ws = domain->MakeWorkspace();
  Trajectory t = domain->Rollout(*ws, domain->DefaultScenario(), Eigen::VectorXd::Zero(20));
  EXPECT_NO_THROW(ValidateTrajectory(*domain, t, "t"));
  Trajectory wrong = t;
  wrong.controls.conservativeResize(5);
  EXPECT_THROW(ValidateTrajectory(*domain, wrong, "t"), std::invalid_argument);
  wrong = t;
  wrong.domain = "lander";
  EXPECT_THROW(ValidateTrajectory(*domain, wrong, "t"), std::invalid_argument);
  wrong = t;
  wrong.features[0] = std::nan("");
  EXPECT_THROW(ValidateTrajectory(*domain, wrong, "t"), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
