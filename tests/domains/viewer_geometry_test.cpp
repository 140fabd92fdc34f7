// What the web page draws comes from Domain::ViewerJson: the geometry it adds for the page is
// checked against the domain's own numbers (Fetch's links against the stored grip site, Lander's
// flames against the engines the controls fire, Driver's road against its lanes).

#include <gtest/gtest.h>

#include <cmath>

#include "domains/domain.hpp"
#include "domains/lander/lander_world.hpp"

namespace dempref {
namespace {

double Norm3(const nlohmann::json& a, const nlohmann::json& b) {
  double s = 0.0;
  for (int k = 0; k < 3; ++k) s += std::pow(a[k].get<double>() - b[k].get<double>(), 2);
  return std::sqrt(s);
}

TEST(ViewerGeometry, FetchPosesEveryLinkOfEveryStoredState) {
  const auto domain = MakeDomain("fetch", {{"steps", 30}, {"chunks", 3}});
  auto ws = domain->MakeWorkspace();
  Eigen::VectorXd controls = Eigen::VectorXd::Zero(domain->ControlDim());
  controls[0] = 0.8;   // chunk 0 moves the gripper along +x
  controls[9] = -0.7;  // chunk 1 along -z
  const Trajectory t = domain->Rollout(*ws, domain->DefaultScenario(), controls);
  const nlohmann::json v = domain->ViewerJson(t);
  const nlohmann::json& arm = v.at("arm");
  const nlohmann::json& links = arm.at("links");
  const nlohmann::json& frames = arm.at("frames");
  ASSERT_EQ(frames.size(), static_cast<std::size_t>(t.states.rows()));
  int moving = 0, gripper = -1;
  for (const auto& link : links) {
    const std::string type = link.at("type");
    EXPECT_TRUE(type == "box" || type == "capsule") << type;
    EXPECT_EQ(link.at("size").size(), type == "box" ? 3u : 2u);
    EXPECT_EQ(link.contains("moving"), !link.contains("pose")) << link.at("name");
    if (link.contains("moving")) {
      EXPECT_EQ(link.at("moving").get<int>(), moving);
      if (link.at("name") == "gripper_link") gripper = moving;
      ++moving;
    }
  }
  EXPECT_GE(links.size(), 15u);  // base, torso, head and the arm's links and fingers
  ASSERT_GE(gripper, 0);
  for (std::size_t r = 0; r < frames.size(); ++r) {
    ASSERT_EQ(frames[r].size(), static_cast<std::size_t>(moving));
    for (const auto& pose : frames[r]) {
      const double qn = std::hypot(std::hypot(pose[3].get<double>(), pose[4].get<double>()),
                                   std::hypot(pose[5].get<double>(), pose[6].get<double>()));
      EXPECT_NEAR(qn, 1.0, 1e-3);
    }
    // The model puts the gripper_link box 0.093 m behind the body origin and the grip site 0.02 m
    // in front of it: the drawn box is 0.113 m from the stored grip position in every frame.
    const nlohmann::json grip = {t.states(r, 7), t.states(r, 8), t.states(r, 9)};
    EXPECT_NEAR(Norm3(frames[r][gripper], grip), 0.113, 1e-3) << "frame " << r;
  }
  // The arm moved, so its drawn poses did too.
  EXPECT_GT(Norm3(frames.front()[gripper], frames.back()[gripper]), 0.02);
}

TEST(ViewerGeometry, LanderEnginesFollowGymsThresholds) {
  const LanderEngines off = LanderEngines::FromAction(0.0, 0.5);
  EXPECT_EQ(off.main_power, 0.0);
  EXPECT_EQ(off.side_power, 0.0);
  const LanderEngines both = LanderEngines::FromAction(0.5, -0.75);
  EXPECT_DOUBLE_EQ(both.main_power, 0.75);
  EXPECT_DOUBLE_EQ(both.side_power, 0.75);
  EXPECT_EQ(both.side_direction, -1.0);
  const LanderEngines clipped = LanderEngines::FromAction(7.0, 3.0);
  EXPECT_DOUBLE_EQ(clipped.main_power, 1.0);
  EXPECT_DOUBLE_EQ(clipped.side_power, 1.0);
  const LanderEngines nan = LanderEngines::FromAction(std::nan(""), std::nan(""));
  EXPECT_EQ(nan.main_power, 0.0);
  EXPECT_EQ(nan.side_power, 0.0);
}

TEST(ViewerGeometry, LanderFlamesShowTheEnginesEachStepFires) {
  const auto domain = MakeDomain("lander", {{"steps", 40}, {"chunks", 4}});
  auto ws = domain->MakeWorkspace();
  // chunk 0: main only; 1: side +; 2: nothing; 3: main and side -
  Eigen::VectorXd controls(8);
  controls << 1.0, 0.0, -1.0, 1.0, -0.5, 0.2, 0.4, -0.9;
  const Trajectory t = domain->Rollout(*ws, Eigen::VectorXd(0), controls);
  const nlohmann::json v = domain->ViewerJson(t);
  EXPECT_DOUBLE_EQ(v.at("dt").get<double>(), 1.0 / 50.0);
  const nlohmann::json& frames = v.at("frames");
  ASSERT_GE(frames.size(), 2u);
  EXPECT_TRUE(frames[0].at("flames").empty());  // reset()'s step fires nothing
  for (std::size_t f = 1; f < frames.size(); ++f) {
    const int chunk = static_cast<int>((f - 1) / 10);
    const LanderEngines e = LanderEngines::FromAction(controls[2 * chunk], controls[2 * chunk + 1]);
    std::size_t expected = (e.main_power > 0.0 ? 1 : 0) + (e.side_power > 0.0 ? 1 : 0);
    ASSERT_EQ(frames[f].at("flames").size(), expected) << "frame " << f;
    for (const auto& flame : frames[f].at("flames")) {
      const std::string engine = flame.at("engine");
      if (engine == "main") {
        EXPECT_DOUBLE_EQ(flame.at("power").get<double>(), e.main_power);
        // The main flame points away from the hull's top: below its nozzle for a near-upright body.
        EXPECT_LT(flame.at("to")[1].get<double>(), flame.at("from")[1].get<double>());
      } else {
        EXPECT_EQ(engine, e.side_direction > 0 ? "side_left" : "side_right");
        EXPECT_DOUBLE_EQ(flame.at("power").get<double>(), e.side_power);
      }
      // The nozzle is on the body: within the hull's reach of its centre.
      double cx = 0.0, cy = 0.0;
      for (const auto& p : frames[f].at("lander")) {
        cx += p[0].get<double>() / 6.0;
        cy += p[1].get<double>() / 6.0;
      }
      EXPECT_LT(std::hypot(flame.at("from")[0].get<double>() - cx,
                           flame.at("from")[1].get<double>() - cy),
                1.0);
    }
  }
}

TEST(ViewerGeometry, DriverRoadEdgesBoundTheLanes) {
  const auto domain = MakeDomain("driver");
  auto ws = domain->MakeWorkspace();
  const Trajectory t =
      domain->Rollout(*ws, domain->DefaultScenario(), Eigen::VectorXd::Zero(domain->ControlDim()));
  const nlohmann::json v = domain->ViewerJson(t);
  const double width = v.at("lane_width").get<double>();
  const auto& centres = v.at("lane_centres");
  EXPECT_NEAR(v.at("road_edges")[0].get<double>(), centres.front().get<double>() - width / 2,
              1e-12);
  EXPECT_NEAR(v.at("road_edges")[1].get<double>(), centres.back().get<double>() + width / 2, 1e-12);
  EXPECT_EQ(v.at("agent").size(), static_cast<std::size_t>(t.states.rows()));
  EXPECT_EQ(v.at("other").size(), static_cast<std::size_t>(t.states.rows()));
}

}  // namespace
}  // namespace dempref
