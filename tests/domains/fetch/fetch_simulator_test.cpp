#include "domains/fetch/fetch_simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace dempref {
namespace {

// The embedded model with one piece of text replaced (the test fails if the text is not there).
std::string PatchedXml(const std::string& from, const std::string& to) {
  std::string xml(EmbeddedFetchModelXml());
  const size_t at = xml.find(from);
  if (at == std::string::npos)
    throw std::runtime_error("test patch: \"" + from + "\" not in the model");
  return xml.replace(at, from.size(), to);
}

FetchSimulator SimulatorFromXml(const std::string& xml,
                                const FetchScene& scene = FetchTrainScene()) {
  return FetchSimulator(LoadMjcfFromMemory({{"fetch.xml", xml}}, "patched model"), scene, 0.38,
                        "patched model");
}

std::vector<double> RandomActions(int steps, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> a(7 * steps);
  for (double& x : a) x = u(rng);
  return a;
}

Eigen::Vector3d Grip(const FetchSimulator& sim, const mjData* d) {
  double s[FetchSimulator::kStateDim];
  sim.ReadState(d, s);
  return Eigen::Vector3d(s[7], s[8], s[9]);
}

TEST(FetchSimulator, EmbeddedModelIsTheSourceFile) {
  std::ifstream in(std::string(DEMPREF_SOURCE_DIR) + "/domains/fetch/model/fetch_reach.xml",
                   std::ios::binary);
  ASSERT_TRUE(in.good());
  std::ostringstream text;
  text << in.rdbuf();
  EXPECT_EQ(std::string(EmbeddedFetchModelXml()), text.str());
}

TEST(FetchSimulator, ModelHasTheReferenceTimestepAndDegreesOfFreedom) {
  const FetchSimulator sim = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  EXPECT_EQ(sim.model().opt.timestep, 0.0005);
  EXPECT_NEAR(sim.ControlStepSeconds(), 0.01, 1e-15);
  EXPECT_EQ(sim.model().nv, 8);  // torso lift + 7 arm joints; base, head and fingers are fixed
  EXPECT_EQ(sim.model().nmocap, 1);
}

TEST(FetchSimulator, ResetPutsTheArmAtTheStartConfigurationWithTheMocapOnTheGripper) {
  for (const FetchScene& scene : {FetchTrainScene(), FetchTestScene()}) {
    const FetchSimulator sim = FetchSimulator::Embedded(scene, 0.38);
    MjDataPtr d = sim.MakeData();
    sim.Reset(d.get());
    double s[FetchSimulator::kStateDim];
    sim.ReadState(d.get(), s);
    for (int i = 0; i < 7; ++i) EXPECT_EQ(s[i], scene.arm_start[i]) << scene.name << " joint " << i;
    const int torso =
        sim.model().jnt_qposadr[mj_name2id(&sim.model(), mjOBJ_JOINT, "torso_lift_joint")];
    EXPECT_EQ(d->qpos[torso], 0.38);
    for (int k = 0; k < sim.model().nv; ++k) EXPECT_EQ(d->qvel[k], 0.0);
    double p[3], q[4];
    sim.ReadGripperPose(d.get(), p, q);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(d->mocap_pos[k], p[k]);
    for (int k = 0; k < 4; ++k) EXPECT_EQ(d->mocap_quat[k], q[k]);
    // The primitive shapes do not touch at the start (gym's convex mesh hulls do: torso/shoulder).
    EXPECT_EQ(d->ncon, 0) << scene.name;
  }
  EXPECT_EQ(FetchTestScene().arm_start[0], -FetchTrainScene().arm_start[0]);
}

TEST(FetchSimulator, InitialGripperPositionAgainstTheReferenceDemo) {
  // The reference's stored demo starts at (1.0172, 1.5922, 1.1718) (facts §4).
  const Eigen::Vector3d demo(1.0172, 1.5922, 1.1718);
  const FetchSimulator sim = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  MjDataPtr d = sim.MakeData();
  sim.Reset(d.get());
  const Eigen::Vector3d p = Grip(sim, d.get());
  std::printf("grip after reset, torso 0.38: (%.5f, %.5f, %.5f); demo (1.0172, 1.5922, 1.1718)\n",
              p[0], p[1], p[2]);
  EXPECT_NEAR(p[0], demo[0], 1e-4);
  EXPECT_NEAR(p[1], demo[1], 1e-4);
  // The demo is exactly one torso height lower: it was recorded with the torso at 0.
  EXPECT_NEAR(p[2] - demo[2], 0.38, 2e-4);

  const FetchSimulator low = FetchSimulator::Embedded(FetchTrainScene(), 0.0);
  MjDataPtr dl = low.MakeData();
  low.Reset(dl.get());
  const Eigen::Vector3d pl = Grip(low, dl.get());
  std::printf("grip after reset, torso 0: (%.5f, %.5f, %.5f)\n", pl[0], pl[1], pl[2]);
  EXPECT_LT((pl - demo).cwiseAbs().maxCoeff(), 2e-4);
}

TEST(FetchSimulator, ScenesAreWrittenIntoTheModel) {
  const FetchScene scene = FetchTestScene();
  const FetchSimulator sim = FetchSimulator::Embedded(scene, 0.38);
  const mjModel& m = sim.model();
  const int body = mj_name2id(&m, mjOBJ_BODY, "obstacle");
  const int geom = m.body_geomadr[body];
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(m.body_pos[3 * body + k], scene.obstacle.center[k]);
    EXPECT_EQ(m.geom_size[3 * geom + k], scene.obstacle.half_size[k]);
  }
  EXPECT_DOUBLE_EQ(m.geom_rbound[geom], scene.obstacle.half_size.norm());
  MjDataPtr d = sim.MakeData();
  sim.Reset(d.get());
  const int goal = mj_name2id(&m, mjOBJ_BODY, "goal");
  for (int k = 0; k < 3; ++k) EXPECT_EQ(d->xpos[3 * goal + k], scene.goal.center[k]);
  EXPECT_THROW(FetchSceneByName("moon"), std::invalid_argument);
}

TEST(FetchSimulator, StepPlacesTheMocapAtTheGripperPosePlusTheScaledAction) {
  const FetchSimulator sim = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  MjDataPtr d = sim.MakeData();
  sim.Reset(d.get());
  const double a[7] = {0.4, -0.2, 1.0, 0.1, -0.3, 0.2, 0.05};
  for (int step = 0; step < 3; ++step) {
    double p[3], q[4];
    sim.ReadGripperPose(d.get(), p, q);
    sim.Step(d.get(), a);
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(d->mocap_pos[k], p[k] + 0.05 * a[k]);
    double sum[4], norm = 0;
    for (int k = 0; k < 4; ++k) {
      sum[k] = q[k] + a[3 + k];
      norm += sum[k] * sum[k];
    }
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(d->mocap_quat[k], sum[k] / std::sqrt(norm), 1e-15);
  }
  // A quaternion delta that cancels the gripper's keeps its orientation instead of the identity.
  double p[3], q[4];
  sim.ReadGripperPose(d.get(), p, q);
  const double cancel[7] = {0, 0, 0, -q[0], -q[1], -q[2], -q[3]};
  sim.Step(d.get(), cancel);
  // (MuJoCo renormalises mocap_quat in place, hence the last-bit tolerance.)
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(d->mocap_quat[k], q[k], 1e-15);
}

TEST(FetchSimulator, PositionActionsMoveTheGripperAlongThatAxis) {
  const FetchSimulator sim = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  MjDataPtr d = sim.MakeData();
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      sim.Reset(d.get());
      const Eigen::Vector3d start = Grip(sim, d.get());
      double a[7] = {0, 0, 0, 0, 0, 0, 0};
      a[axis] = sign;
      for (int i = 0; i < 5; ++i) sim.Step(d.get(), a);
      const Eigen::Vector3d moved = Grip(sim, d.get()) - start;
      // Up to 5 cm per step is asked for; the soft weld follows part of it.
      EXPECT_GT(sign * moved[axis], 0.02)
          << "axis " << axis << " sign " << sign << " moved " << moved.transpose();
      for (int other = 0; other < 3; ++other) {
        if (other != axis) {
          EXPECT_LT(std::abs(moved[other]), std::abs(moved[axis])) << "axis " << axis;
        }
      }
    }
  }
}

TEST(FetchSimulator, RestartFromACheckpointIsBitExact) {
  const FetchSimulator sim = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  const std::vector<double> actions = RandomActions(20, 7);
  MjDataPtr d = sim.MakeData();
  sim.Reset(d.get());
  FetchSimulator::Checkpoint checkpoint = sim.MakeCheckpoint();
  std::vector<double> full, restarted;
  double s[FetchSimulator::kStateDim];
  for (int step = 0; step < 20; ++step) {
    if (step == 8) sim.Save(d.get(), &checkpoint);
    sim.Step(d.get(), actions.data() + 7 * step);
    sim.ReadState(d.get(), s);
    if (step >= 8) full.insert(full.end(), s, s + FetchSimulator::kStateDim);
  }
  // Into a fresh mjData and into one that has simulated something else.
  MjDataPtr fresh = sim.MakeData();
  for (mjData* target : {fresh.get(), d.get()}) {
    restarted.clear();
    sim.Restore(checkpoint, target);
    for (int step = 8; step < 20; ++step) {
      sim.Step(target, actions.data() + 7 * step);
      sim.ReadState(target, s);
      restarted.insert(restarted.end(), s, s + FetchSimulator::kStateDim);
    }
    ASSERT_EQ(restarted.size(), full.size());
    EXPECT_EQ(std::memcmp(restarted.data(), full.data(), full.size() * sizeof(double)), 0);
  }
}

TEST(FetchSimulator, UnstableSimulationIsAnErrorNotASilentReset) {
  // Gravity of 1e12 m/s^2 sends qacc past MuJoCo's bad-number threshold in the first step.
  const FetchSimulator sim = SimulatorFromXml(PatchedXml(
      "<option timestep=\"0.0005\">", "<option timestep=\"0.0005\" gravity=\"0 0 -1e12\">"));
  MjDataPtr d = sim.MakeData();
  const double zero[7] = {0, 0, 0, 0, 0, 0, 0};
  for (int attempt = 0; attempt < 2; ++attempt) {
    sim.Reset(d.get());
    try {
      sim.Step(d.get(), zero);
      FAIL() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("bad qacc"), std::string::npos) << e.what();
    }
  }
}

TEST(FetchSimulator, ModelsWithoutTheRequiredPartsAreRejectedByName) {
  const auto message = [](const std::string& xml) -> std::string {
    try {
      SimulatorFromXml(xml);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_NE(message(PatchedXml("<site name=\"grip\"", "<site name=\"grasp\"")).find("\"grip\""),
            std::string::npos);
  EXPECT_NE(message(PatchedXml("mocap=\"true\"", "mocap=\"false\"")).find("mocap"),
            std::string::npos);
  EXPECT_NE(message(PatchedXml("<weld body1=\"mocap\"", "<weld active=\"false\" body1=\"mocap\""))
                .find("weld"),
            std::string::npos);
  EXPECT_NE(
      message(PatchedXml("name=\"elbow_flex_joint\"", "name=\"elbow\"")).find("elbow_flex_joint"),
      std::string::npos);
  EXPECT_NE(message(PatchedXml("<geom name=\"obstacle\" class=\"scene_box\"",
                               "<geom name=\"obstacle\" class=\"scene_box\" type=\"sphere\""))
                .find("\"obstacle\""),
            std::string::npos);
}

}  // namespace
}  // namespace dempref
