#pragma once
// The Fetch Reach simulation of the DemPref reference (facts §4) on MuJoCo 2.2: the project's own
// primitive-geometry Fetch arm model, the scene variants, reset to the start configuration and the
// mocap control step. FetchDomain builds on this; tests and benchmarks use it directly.
//
// Control step (gym robotics' mocap_set_action, as the reference uses it): the mocap is put on the
// gripper_link body pose, then moved by 0.05 * a[0:3] (metres, world frame) and its quaternion gets
// a[3:7] added component-wise. gym leaves the sum unnormalised and MuJoCo normalises mocap
// quaternions when it uses them; here the sum is normalised before it is stored (same pose), and a
// sum of norm < 1e-9 keeps the gripper's orientation (MuJoCo would take the identity). Then 20
// physics steps, then a kinematics pass so positions match the new joint angles (gym's FetchReach
// calls sim.forward() after every step to re-block the fingers).

#include <Eigen/Core>
#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "domains/fetch/mujoco_support.hpp"

namespace dempref {

// The MJCF text of the project's Fetch Reach model (domains/fetch/model/fetch_reach.xml), compiled
// into the library so binaries do not depend on the source tree.
std::string_view EmbeddedFetchModelXml();

// An axis-aligned box of the scene: centre and MuJoCo half-extents, in metres (world frame).
struct FetchBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_size = Eigen::Vector3d::Zero();
};

// One DemPref scene variant: the three static boxes and the arm's start configuration.
struct FetchScene {
  std::string name;
  FetchBox table;
  FetchBox obstacle;
  FetchBox goal;
  // shoulder_pan, shoulder_lift, upperarm_roll, elbow_flex, forearm_roll, wrist_flex, wrist_roll
  // (rad).
  std::array<double, 7> arm_start{};
};

// FetchReach-v1 with dempref_obstacles.xml: table, obstacle (1.55, 0.9, 0.53) and goal (1.4, 0.5,
// 0.4).
FetchScene FetchTrainScene();
// FetchReachTest-v1: obstacle and goal moved and resized, start shoulder_pan negated.
FetchScene FetchTestScene();
// "train" or "test"; throws std::invalid_argument naming the bad name.
FetchScene FetchSceneByName(const std::string& name);

// The immutable simulator: an mjModel (shared read-only by every thread) plus the ids it needs.
// All mjData passed in must come from MakeData() of the same simulator.
class FetchSimulator {
 public:
  static constexpr int kArmJoints = 7;
  static constexpr int kActionDim = 7;
  static constexpr int kStateDim = 10;            // 7 arm joint angles, then the grip site position
  static constexpr int kSubsteps = 20;            // physics steps per control step
  static constexpr double kPositionScale = 0.05;  // metres of mocap motion per unit of a[0:3]
  // Joint names in state order.
  static const std::array<const char*, kArmJoints>& ArmJointNames();

  // Takes a compiled model that holds the names listed in fetch_reach.xml's header; writes the
  // scene's box positions and sizes into it. Throws std::invalid_argument naming what is missing or
  // malformed (`where` prefixes the message: a file name or "embedded model").
  FetchSimulator(MjModelPtr model, const FetchScene& scene, double torso_lift,
                 const std::string& where);

  // The embedded model with a scene.
  static FetchSimulator Embedded(const FetchScene& scene, double torso_lift);

  const mjModel& model() const { return *model_; }
  const FetchScene& scene() const { return scene_; }
  double torso_lift() const { return torso_lift_; }
  // Seconds per control step (kSubsteps physics steps).
  double ControlStepSeconds() const { return kSubsteps * model_->opt.timestep; }

  MjDataPtr MakeData() const;

  // Start configuration: zero velocities, torso and arm at the start angles, mocap on the gripper,
  // then mj_forward. Throws std::runtime_error if MuJoCo flags the state as bad.
  void Reset(mjData* data) const;

  // One control step with `action` (7 numbers, already clipped by the caller). Throws
  // std::runtime_error naming the MuJoCo warning when the simulation goes unstable (MuJoCo would
  // silently reset the state) or runs out of contact/constraint space.
  void Step(mjData* data, const double* action) const;

  // The 10-number state: arm joint angles then the grip site's world position.
  void ReadState(const mjData* data, double* state) const;
  // Puts the torso at its lift and the arm at `joints` (7 angles, state order), then recomputes
  // positions only (mj_kinematics): how a viewer poses the links of a stored state.
  void SetArmPose(mjData* data, const double* joints) const;
  // The gripper_link body's world position and quaternion (what the next step's mocap starts from).
  void ReadGripperPose(const mjData* data, double* position, double* quaternion) const;

  // Everything mj_step reads from one step to the next, so a rollout can restart from it and match
  // the uninterrupted rollout bit for bit.
  struct Checkpoint {
    std::vector<double> qpos, qvel, act, mocap_pos, mocap_quat, qacc_warmstart;
    double time = 0.0;
  };
  Checkpoint MakeCheckpoint() const;  // sized for this model, so Save does not allocate
  void Save(const mjData* data, Checkpoint* checkpoint) const;
  // Restores the state, clears the warning counters and recomputes positions.
  void Restore(const Checkpoint& checkpoint, mjData* data) const;

 private:
  void ThrowIfUnstable(const mjData* data, const char* when) const;

  MjModelPtr model_;
  FetchScene scene_;
  double torso_lift_;
  std::array<int, kArmJoints> arm_qpos_adr_{};
  int torso_qpos_adr_ = -1;
  int gripper_body_ = -1;
  int grip_site_ = -1;
  int mocap_index_ = -1;
};

}  // namespace dempref
