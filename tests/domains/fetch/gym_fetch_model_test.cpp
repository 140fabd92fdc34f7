// The project's primitive Fetch arm against gym's original mesh model (read from ../shared when it
// is there): same kinematic chain, masses, inertias and joint properties.

#include "domains/fetch/gym_fetch_model.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

namespace dempref {
namespace {

const std::string kGymAssets = std::string(DEMPREF_SHARED_DIR) + "/reference/gym-fetch-assets";

#define SKIP_WITHOUT_GYM_ASSETS()                                                    \
  if (!GymFetchAssetsPresent(kGymAssets)) {                                          \
    std::printf("gym Fetch assets not found in %s: skipping\n", kGymAssets.c_str()); \
    GTEST_SKIP() << "gym Fetch assets not found in " << kGymAssets;                  \
  }

int Id(const mjModel* m, mjtObj type, const std::string& name) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) throw std::runtime_error("no object named " + name);
  return id;
}

// Arm bodies and joints both models have, by their names in our model.
const char* const kBodies[] = {
    "torso_lift_link",       "shoulder_pan_link",     "shoulder_lift_link",
    "upperarm_roll_link",    "elbow_flex_link",       "forearm_roll_link",
    "wrist_flex_link",       "wrist_roll_link",       "gripper_link",
    "r_gripper_finger_link", "l_gripper_finger_link", "head_pan_link",
    "head_tilt_link",        "torso_fixed_link",      "base_link"};
const char* const kJoints[] = {"torso_lift_joint",    "shoulder_pan_joint", "shoulder_lift_joint",
                               "upperarm_roll_joint", "elbow_flex_joint",   "forearm_roll_joint",
                               "wrist_flex_joint",    "wrist_roll_joint"};

TEST(GymFetchModel, GripperForwardKinematicsMatchTheMeshModelAtRandomConfigurations) {
  SKIP_WITHOUT_GYM_ASSETS();
  const MjModelPtr gym = LoadGymFetchModel(kGymAssets, nullptr);
  const FetchSimulator ours = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  const mjModel* m = &ours.model();
  MjDataPtr gd = MakeMjData(*gym), od = ours.MakeData();
  std::mt19937 rng(2024);
  const int gym_grip = Id(gym.get(), mjOBJ_SITE, "robot0:grip"),
            our_grip = Id(m, mjOBJ_SITE, "grip");
  const int gym_gripper = Id(gym.get(), mjOBJ_BODY, "robot0:gripper_link");
  const int our_gripper = Id(m, mjOBJ_BODY, "gripper_link");
  double worst_position = 0, worst_rotation = 0;
  for (int trial = 0; trial < 50; ++trial) {
    mj_resetData(gym.get(), gd.get());
    mj_resetData(m, od.get());
    for (int i = 0; i < 3; ++i) {
      gd->qpos[gym->jnt_qposadr[Id(gym.get(), mjOBJ_JOINT, "robot0:slide" + std::to_string(i))]] =
          kGymBaseSlides[i];
    }
    for (const char* name : kJoints) {
      const int gj = Id(gym.get(), mjOBJ_JOINT, std::string("robot0:") + name);
      const int oj = Id(m, mjOBJ_JOINT, name);
      double lo = -M_PI, hi = M_PI;
      if (m->jnt_limited[oj]) {
        lo = m->jnt_range[2 * oj];
        hi = m->jnt_range[2 * oj + 1];
      }
      const double q = std::uniform_real_distribution<double>(lo, hi)(rng);
      gd->qpos[gym->jnt_qposadr[gj]] = q;
      od->qpos[m->jnt_qposadr[oj]] = q;
    }
    mj_kinematics(gym.get(), gd.get());
    mj_kinematics(m, od.get());
    for (int k = 0; k < 3; ++k) {
      worst_position = std::max(worst_position, std::abs(gd->site_xpos[3 * gym_grip + k] -
                                                         od->site_xpos[3 * our_grip + k]));
    }
    for (int k = 0; k < 9; ++k) {
      worst_rotation = std::max(
          worst_rotation, std::abs(gd->xmat[9 * gym_gripper + k] - od->xmat[9 * our_gripper + k]));
    }
  }
  std::printf(
      "50 random configurations: grip site differs by at most %.3g m, gripper rotation by %.3g\n",
      worst_position, worst_rotation);
  EXPECT_LT(worst_position, 1e-9);
  EXPECT_LT(worst_rotation, 1e-9);
}

TEST(GymFetchModel, MassesInertiasAndJointPropertiesAreTheMeshModels) {
  SKIP_WITHOUT_GYM_ASSETS();
  const MjModelPtr gym = LoadGymFetchModel(kGymAssets, nullptr);
  const FetchSimulator ours = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  const mjModel* m = &ours.model();
  for (const char* name : kBodies) {
    const int gb = Id(gym.get(), mjOBJ_BODY, std::string("robot0:") + name),
              ob = Id(m, mjOBJ_BODY, name);
    EXPECT_DOUBLE_EQ(m->body_mass[ob], gym->body_mass[gb]) << name;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(m->body_inertia[3 * ob + k], gym->body_inertia[3 * gb + k], 1e-12) << name;
      EXPECT_NEAR(m->body_ipos[3 * ob + k], gym->body_ipos[3 * gb + k], 1e-12) << name;
    }
    for (int k = 0; k < 4; ++k)
      EXPECT_NEAR(m->body_iquat[4 * ob + k], gym->body_iquat[4 * gb + k], 1e-12) << name;
  }
  for (const char* name : kJoints) {
    const int gj = Id(gym.get(), mjOBJ_JOINT, std::string("robot0:") + name),
              oj = Id(m, mjOBJ_JOINT, name);
    EXPECT_EQ(m->jnt_type[oj], gym->jnt_type[gj]) << name;
    EXPECT_EQ(m->jnt_limited[oj], gym->jnt_limited[gj]) << name;
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(m->jnt_axis[3 * oj + k], gym->jnt_axis[3 * gj + k]) << name;
    if (m->jnt_limited[oj]) {
      EXPECT_EQ(m->jnt_range[2 * oj], gym->jnt_range[2 * gj]) << name;
      EXPECT_EQ(m->jnt_range[2 * oj + 1], gym->jnt_range[2 * gj + 1]) << name;
    }
    EXPECT_EQ(m->jnt_stiffness[oj], gym->jnt_stiffness[gj]) << name;
    const int od = m->jnt_dofadr[oj], gd = gym->jnt_dofadr[gj];
    EXPECT_EQ(m->dof_damping[od], gym->dof_damping[gd]) << name;
    EXPECT_EQ(m->dof_armature[od], gym->dof_armature[gd]) << name;
  }
  // The mocap weld: same solver parameters, the mocap frame on the gripper frame.
  ASSERT_EQ(m->neq, 1);
  for (int k = 0; k < mjNREF; ++k) EXPECT_EQ(m->eq_solref[k], gym->eq_solref[k]);
  for (int k = 0; k < mjNIMP; ++k) EXPECT_EQ(m->eq_solimp[k], gym->eq_solimp[k]);
  const double identity[7] = {0, 0, 0, 1, 0, 0, 0};
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(m->eq_data[3 + k], identity[k]);    // after the anchor
    EXPECT_EQ(gym->eq_data[3 + k], identity[k]);  // as gym's reset_mocap_welds leaves it
  }
}

TEST(GymFetchModel, DemprefPatchReplacesTheStockTableAndTimestep) {
  SKIP_WITHOUT_GYM_ASSETS();
  const FetchScene scene = FetchTestScene();
  const MjModelPtr gym = LoadGymFetchModel(kGymAssets, &scene);
  EXPECT_EQ(gym->opt.timestep, 0.0005);
  EXPECT_LT(mj_name2id(gym.get(), mjOBJ_BODY, "table0"), 0);
  const int obstacle = Id(gym.get(), mjOBJ_BODY, "obstacle");
  for (int k = 0; k < 3; ++k) EXPECT_EQ(gym->body_pos[3 * obstacle + k], scene.obstacle.center[k]);
  EXPECT_THROW(LoadGymFetchModel("/nonexistent/gym", nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
