#include "domains/fetch/fetch_simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

// Generated from model/fetch_reach.xml at build time (see CMakeLists.txt).
namespace dempref::fetch_generated {
extern const char kFetchReachXml[];
extern const unsigned long kFetchReachXmlSize;
}  // namespace dempref::fetch_generated

namespace dempref {
namespace {

constexpr const char* kTorsoJointName = "torso_lift_joint";

// Warnings that mean the step's result cannot be trusted: MuJoCo resets a state with NaN/huge
// numbers and drops contacts or constraints that do not fit, then carries on.
constexpr int kFatalWarnings[] = {mjWARN_INERTIA, mjWARN_CONTACTFULL, mjWARN_CNSTRFULL,
                                  mjWARN_BADQPOS, mjWARN_BADQVEL,     mjWARN_BADQACC,
                                  mjWARN_BADCTRL};

const char* WarningName(int w) {
  switch (w) {
    case mjWARN_INERTIA:
      return "singular inertia";
    case mjWARN_CONTACTFULL:
      return "contact buffer full";
    case mjWARN_CNSTRFULL:
      return "constraint buffer full";
    case mjWARN_BADQPOS:
      return "bad qpos";
    case mjWARN_BADQVEL:
      return "bad qvel";
    case mjWARN_BADQACC:
      return "bad qacc";
    case mjWARN_BADCTRL:
      return "bad ctrl";
    default:
      return "warning";
  }
}

int RequireId(const mjModel& m, mjtObj type, const std::string& name, const char* kind,
              const std::string& where) {
  const int id = mj_name2id(&m, type, name.c_str());
  if (id < 0)
    throw std::invalid_argument(where + ": the Fetch model has no " + kind + " named \"" + name +
                                "\"");
  return id;
}

FetchBox Box(double cx, double cy, double cz, double hx, double hy, double hz) {
  FetchBox b;
  b.center = Eigen::Vector3d(cx, cy, cz);
  b.half_size = Eigen::Vector3d(hx, hy, hz);
  return b;
}

}  // namespace

std::string_view EmbeddedFetchModelXml() {
  return std::string_view(fetch_generated::kFetchReachXml, fetch_generated::kFetchReachXmlSize);
}

FetchScene FetchTrainScene() {
  FetchScene s;
  s.name = "train";
  s.table = Box(1.5, 0.75, 0.1, 0.3, 0.706, 0.3);
  s.obstacle = Box(1.55, 0.9, 0.53, 0.2, 0.2, 0.44);
  s.goal = Box(1.4, 0.5, 0.4, 0.065, 0.05, 0.01);
  s.arm_start = {1.364, -0.294, -2.948, 0.906, -0.275, -1.206, 3.086};
  return s;
}

FetchScene FetchTestScene() {
  FetchScene s = FetchTrainScene();
  s.name = "test";
  s.obstacle = Box(1.6, 0.4, 0.53, 0.15, 0.2, 0.22);
  s.goal = Box(1.31, 1.06, 0.4, 0.05, 0.065, 0.01);
  s.arm_start[0] = -s.arm_start[0];
  return s;
}

FetchScene FetchSceneByName(const std::string& name) {
  if (name == "train") return FetchTrainScene();
  if (name == "test") return FetchTestScene();
  throw std::invalid_argument("fetch: unknown scene \"" + name + "\" (known: train, test)");
}

const std::array<const char*, FetchSimulator::kArmJoints>& FetchSimulator::ArmJointNames() {
  static const std::array<const char*, kArmJoints> names = {
      "shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint", "elbow_flex_joint",
      "forearm_roll_joint", "wrist_flex_joint",    "wrist_roll_joint"};
  return names;
}

FetchSimulator::FetchSimulator(MjModelPtr model, const FetchScene& scene, double torso_lift,
                               const std::string& where)
    : model_(std::move(model)), scene_(scene), torso_lift_(torso_lift) {
  if (!model_) throw std::invalid_argument(where + ": null model");
  mjModel& m = *model_;

  const auto hinge_or_slide = [&](const std::string& name, int type) {
    const int j = RequireId(m, mjOBJ_JOINT, name, "joint", where);
    if (m.jnt_type[j] != type) {
      throw std::invalid_argument(where + ": joint \"" + name + "\" must be a " +
                                  (type == mjJNT_HINGE ? "hinge" : "slide") + " joint");
    }
    return m.jnt_qposadr[j];
  };
  for (int i = 0; i < kArmJoints; ++i)
    arm_qpos_adr_[i] = hinge_or_slide(ArmJointNames()[i], mjJNT_HINGE);
  torso_qpos_adr_ = hinge_or_slide(kTorsoJointName, mjJNT_SLIDE);

  gripper_body_ = RequireId(m, mjOBJ_BODY, "gripper_link", "body", where);
  grip_site_ = RequireId(m, mjOBJ_SITE, "grip", "site", where);
  const int mocap_body = RequireId(m, mjOBJ_BODY, "mocap", "body", where);
  mocap_index_ = m.body_mocapid[mocap_body];
  if (mocap_index_ < 0)
    throw std::invalid_argument(where + ": body \"mocap\" must have mocap=\"true\"");
  bool welded = false;
  for (int e = 0; e < m.neq; ++e) {
    const int a = m.eq_obj1id[e], b = m.eq_obj2id[e];
    if (m.eq_type[e] == mjEQ_WELD && m.eq_active[e] &&
        ((a == mocap_body && b == gripper_body_) || (a == gripper_body_ && b == mocap_body))) {
      welded = true;
    }
  }
  if (!welded)
    throw std::invalid_argument(where +
                                ": no active weld between bodies \"mocap\" and \"gripper_link\"");

  // The scene boxes are written into the model so one XML serves every scene variant.
  const auto place = [&](const char* name, const FetchBox& box) {
    const int b = RequireId(m, mjOBJ_BODY, name, "body", where);
    const int g = m.body_geomadr[b];
    if (m.body_parentid[b] != 0 || m.body_jntnum[b] != 0 || m.body_geomnum[b] != 1 ||
        m.geom_type[g] != mjGEOM_BOX ||
        std::abs(m.geom_pos[3 * g]) + std::abs(m.geom_pos[3 * g + 1]) +
                std::abs(m.geom_pos[3 * g + 2]) !=
            0.0) {
      throw std::invalid_argument(
          where + ": body \"" + name +
          "\" must be a jointless child of the world holding one box geom at its origin");
    }
    for (int k = 0; k < 3; ++k) {
      m.body_pos[3 * b + k] = box.center[k];
      m.geom_size[3 * g + k] = box.half_size[k];
    }
    m.geom_rbound[g] = box.half_size.norm();  // broadphase bounding sphere of a box
  };
  place("table", scene_.table);
  place("obstacle", scene_.obstacle);
  place("goal", scene_.goal);
}

FetchSimulator FetchSimulator::Embedded(const FetchScene& scene, double torso_lift) {
  const std::string_view xml = EmbeddedFetchModelXml();
  MjModelPtr model =
      LoadMjcfFromMemory({{"fetch_reach.xml", std::string(xml)}}, "embedded Fetch model");
  return FetchSimulator(std::move(model), scene, torso_lift, "embedded Fetch model");
}

MjDataPtr FetchSimulator::MakeData() const { return MakeMjData(*model_); }

void FetchSimulator::ThrowIfUnstable(const mjData* d, const char* when) const {
  for (int w : kFatalWarnings) {
    if (d->warning[w].number > 0) {
      char head[160];
      std::snprintf(head, sizeof(head), "fetch simulation failed %s at t = %.4f s (%s): ", when,
                    d->time, WarningName(w));
      throw std::runtime_error(head + LastMujocoWarning());
    }
  }
}

void FetchSimulator::Reset(mjData* d) const {
  const mjModel* m = model_.get();
  mj_resetData(m, d);
  d->qpos[torso_qpos_adr_] = torso_lift_;
  for (int i = 0; i < kArmJoints; ++i) d->qpos[arm_qpos_adr_[i]] = scene_.arm_start[i];
  mj_kinematics(m, d);
  mju_copy3(d->mocap_pos + 3 * mocap_index_, d->xpos + 3 * gripper_body_);
  mju_copy4(d->mocap_quat + 4 * mocap_index_, d->xquat + 4 * gripper_body_);
  mj_forward(m, d);
  ThrowIfUnstable(d, "at reset");
}

void FetchSimulator::SetArmPose(mjData* d, const double* joints) const {
  d->qpos[torso_qpos_adr_] = torso_lift_;
  for (int i = 0; i < kArmJoints; ++i) d->qpos[arm_qpos_adr_[i]] = joints[i];
  mj_kinematics(model_.get(), d);
}

void FetchSimulator::Step(mjData* d, const double* a) const {
  const mjModel* m = model_.get();
  const double* gp = d->xpos + 3 * gripper_body_;
  const double* gq = d->xquat + 4 * gripper_body_;
  double* mp = d->mocap_pos + 3 * mocap_index_;
  double* mq = d->mocap_quat + 4 * mocap_index_;
  for (int k = 0; k < 3; ++k) mp[k] = gp[k] + kPositionScale * a[k];
  double q[4], norm2 = 0.0;
  for (int k = 0; k < 4; ++k) {
    q[k] = gq[k] + a[3 + k];
    norm2 += q[k] * q[k];
  }
  const double norm = std::sqrt(norm2);
  if (norm < 1e-9) {
    mju_copy4(mq, gq);
  } else {
    for (int k = 0; k < 4; ++k) mq[k] = q[k] / norm;
  }
  for (int s = 0; s < kSubsteps; ++s) {
    mj_step(m, d);
    ThrowIfUnstable(d, "during a step");
  }
  mj_kinematics(m, d);
}

void FetchSimulator::ReadState(const mjData* d, double* state) const {
  for (int i = 0; i < kArmJoints; ++i) state[i] = d->qpos[arm_qpos_adr_[i]];
  for (int k = 0; k < 3; ++k) state[kArmJoints + k] = d->site_xpos[3 * grip_site_ + k];
}

void FetchSimulator::ReadGripperPose(const mjData* d, double* position, double* quaternion) const {
  mju_copy3(position, d->xpos + 3 * gripper_body_);
  mju_copy4(quaternion, d->xquat + 4 * gripper_body_);
}

FetchSimulator::Checkpoint FetchSimulator::MakeCheckpoint() const {
  const mjModel& m = *model_;
  Checkpoint c;
  c.qpos.resize(m.nq);
  c.qvel.resize(m.nv);
  c.act.resize(m.na);
  c.mocap_pos.resize(3 * m.nmocap);
  c.mocap_quat.resize(4 * m.nmocap);
  c.qacc_warmstart.resize(m.nv);
  return c;
}

void FetchSimulator::Save(const mjData* d, Checkpoint* c) const {
  const mjModel& m = *model_;
  if (static_cast<int>(c->qpos.size()) != m.nq) *c = MakeCheckpoint();
  std::copy(d->qpos, d->qpos + m.nq, c->qpos.begin());
  std::copy(d->qvel, d->qvel + m.nv, c->qvel.begin());
  std::copy(d->act, d->act + m.na, c->act.begin());
  std::copy(d->mocap_pos, d->mocap_pos + 3 * m.nmocap, c->mocap_pos.begin());
  std::copy(d->mocap_quat, d->mocap_quat + 4 * m.nmocap, c->mocap_quat.begin());
  std::copy(d->qacc_warmstart, d->qacc_warmstart + m.nv, c->qacc_warmstart.begin());
  c->time = d->time;
}

void FetchSimulator::Restore(const Checkpoint& c, mjData* d) const {
  const mjModel* m = model_.get();
  std::copy(c.qpos.begin(), c.qpos.end(), d->qpos);
  std::copy(c.qvel.begin(), c.qvel.end(), d->qvel);
  std::copy(c.act.begin(), c.act.end(), d->act);
  std::copy(c.mocap_pos.begin(), c.mocap_pos.end(), d->mocap_pos);
  std::copy(c.mocap_quat.begin(), c.mocap_quat.end(), d->mocap_quat);
  std::copy(c.qacc_warmstart.begin(), c.qacc_warmstart.end(), d->qacc_warmstart);
  d->time = c.time;
  d->pstack =
      0;  // nothing lives on the stack between steps; an aborted step may have left it raised
  for (int w = 0; w < mjNWARNING; ++w) d->warning[w] = mjWarningStat{};
  mj_kinematics(m, d);
}

}  // namespace dempref
