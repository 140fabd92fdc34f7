#include "domains/fetch/fetch_domain.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "common/json_option.hpp"
#include "common/parallel_for.hpp"

namespace dempref {
namespace {

constexpr int kAction = FetchSimulator::kActionDim;
constexpr int kState = FetchSimulator::kStateDim;
constexpr double kTorsoUpper = 0.3861;  // the torso lift joint's upper limit
constexpr int kMaxThreads = 256;

const JsonFields<FetchOptions>& FetchOptionsFields() {
  using O = FetchOptions;
  static const JsonFields<O> fields =
      JsonFields<O>("fetch_options")
          .Text("scene", &O::scene, {"train", "test"})
          .Integer("chunks", &O::chunks, 1, 1000000)
          .Integer("steps", &O::steps, 1, 1000000)
          .Text("model_path", &O::model_path)
          .Integer("jacobian_threads", &O::jacobian_threads, 1, kMaxThreads)
          .Number("torso_lift", &O::torso_lift, Interval::Closed(0.0, kTorsoUpper))
          .Choice("fd_scheme", &O::fd_scheme,
                  {{"forward", O::FdScheme::kForward}, {"central", O::FdScheme::kCentral}})
          .Number("fd_step", &O::fd_step, Interval::AboveUpTo(0.0, 0.1));
  return fields;
}

nlohmann::json Vec3Json(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v[0], v[1], v[2]});
}

// Poses to 0.1 mm (and 1e-4 of a unit quaternion): finer than a viewer draws, and a third of the
// text of full precision for 150 frames of 11 moving links.
double Rounded(double v) { return std::round(v * 1e4) / 1e4; }

// [x, y, z, qw, qx, qy, qz] of geom g in the world, from the last kinematics pass.
nlohmann::json GeomPoseJson(const mjData& d, int g) {
  mjtNum quat[4];
  mju_mat2Quat(quat, d.geom_xmat + 9 * g);
  nlohmann::json pose = nlohmann::json::array();
  for (int k = 0; k < 3; ++k) pose.push_back(Rounded(d.geom_xpos[3 * g + k]));
  for (int k = 0; k < 4; ++k) pose.push_back(Rounded(quat[k]));
  return pose;
}

// The arm's own primitive geometry as a viewer draws it: every geom of the robot (the bodies under
// base_link) with its MuJoCo type and size, fixed ones with their pose, and for the links that move
// (shoulder_pan_link and below) one pose per stored state, in `moving` order.
nlohmann::json ArmLinksJson(const FetchSimulator& sim, const Eigen::MatrixXd& states) {
  const mjModel& m = sim.model();
  const int base = mj_name2id(&m, mjOBJ_BODY, "base_link");
  const int shoulder = mj_name2id(&m, mjOBJ_BODY, "shoulder_pan_link");
  if (base < 0 || shoulder < 0) return nullptr;  // a model without the names draws no links
  MjDataPtr data = sim.MakeData();
  sim.Reset(data.get());
  const auto moves = [&](int body) {
    for (; body > 0; body = m.body_parentid[body]) {
      if (body == shoulder) return true;
    }
    return false;
  };
  nlohmann::json links = nlohmann::json::array();
  std::vector<int> moving;
  sim.SetArmPose(data.get(), states.row(0).data());
  for (int g = 0; g < m.ngeom; ++g) {
    const int body = m.geom_bodyid[g];
    if (m.body_rootid[body] != base) continue;
    const int type = m.geom_type[g];
    if (type != mjGEOM_BOX && type != mjGEOM_CAPSULE) continue;  // the model uses only these
    const char* name = mj_id2name(&m, mjOBJ_GEOM, g);
    nlohmann::json link = {
        {"name", name ? name : ""},
        {"type", type == mjGEOM_BOX ? "box" : "capsule"},
        // box: half-sizes; capsule: radius then half-length along the geom's z axis
        {"size", type == mjGEOM_BOX
                     ? nlohmann::json::array(
                           {m.geom_size[3 * g], m.geom_size[3 * g + 1], m.geom_size[3 * g + 2]})
                     : nlohmann::json::array({m.geom_size[3 * g], m.geom_size[3 * g + 1]})},
        {"rgba",
         {m.geom_rgba[4 * g], m.geom_rgba[4 * g + 1], m.geom_rgba[4 * g + 2],
          m.geom_rgba[4 * g + 3]}}};
    if (moves(body)) {
      link["moving"] = static_cast<int>(moving.size());
      moving.push_back(g);
    } else {
      link["pose"] = GeomPoseJson(*data, g);
    }
    links.push_back(std::move(link));
  }
  nlohmann::json frames = nlohmann::json::array();
  for (Eigen::Index r = 0; r < states.rows(); ++r) {
    const Eigen::VectorXd row = states.row(r).transpose();
    sim.SetArmPose(data.get(), row.data());
    nlohmann::json poses = nlohmann::json::array();
    for (int g : moving) poses.push_back(GeomPoseJson(*data, g));
    frames.push_back(std::move(poses));
  }
  return {{"links", links}, {"frames", frames}};
}

}  // namespace

bool FetchOptions::IsValid(std::string* why) const {
  if (!FetchOptionsFields().Check(*this, why)) return false;
  if (steps % chunks != 0) {
    if (why != nullptr) {
      *why = "steps (" + std::to_string(steps) + ") must be a multiple of chunks (" +
             std::to_string(chunks) + ")";
    }
    return false;
  }
  return true;
}

FetchOptions FetchOptionsFromJson(const nlohmann::json& json, const std::string& path) {
  const FetchOptions o = FetchOptionsFields().FromJson(json, path);
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(path + ": " + why);
  return o;
}

nlohmann::json FetchOptionsToJson(const FetchOptions& o) { return FetchOptionsFields().ToJson(o); }

Eigen::Vector3d FetchStateFeatures(const Eigen::Vector3d& grip, const FetchScene& scene) {
  return Eigen::Vector3d(-25.0 * std::exp(-(grip - scene.goal.center).norm()),
                         -5.0 * std::exp(-std::abs(grip[2] - scene.table.center[2])),
                         40.0 * (1.0 - std::exp(-(grip - scene.obstacle.center).norm())));
}

// Per-thread memory: one mjData per Jacobian lane, the chunk snapshots of the last base rollout,
// its states, per-row features and per-chunk suffix sums.
class FetchDomain::Workspace : public DomainWorkspace {
 public:
  explicit Workspace(const FetchDomain& domain) : owner(&domain) {
    const FetchSimulator& sim = domain.simulator();
    for (int t = 0; t < domain.options().jacobian_threads; ++t) data.push_back(sim.MakeData());
    checkpoints.assign(domain.options().chunks, sim.MakeCheckpoint());
    states.resize(domain.options().steps + 1, kState);
    row_features.resize(kFeatureDim, domain.options().steps + 1);
    clipped.resize(domain.ControlDim());
    perturbed.assign(data.size(), Eigen::VectorXd(domain.ControlDim()));
    base_suffix.resize(domain.options().chunks);
  }

  const FetchDomain* owner;
  std::vector<MjDataPtr> data;
  std::vector<FetchSimulator::Checkpoint> checkpoints;  // state at the start of each chunk
  Eigen::MatrixXd states;                               // (steps + 1) x 10
  Eigen::MatrixXd row_features;                         // 3 x (steps + 1)
  Eigen::VectorXd clipped;                              // controls clipped to [-1, 1]
  std::vector<Eigen::VectorXd> perturbed;               // per lane
  std::vector<Eigen::Vector3d> base_suffix;             // per chunk, see DoFeaturesAndJacobians
};

FetchDomain::FetchDomain(const FetchOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("fetch options: " + why);
  const FetchScene scene = FetchSceneByName(options_.scene);
  if (options_.model_path.empty()) {
    simulator_ = std::make_unique<const FetchSimulator>(
        FetchSimulator::Embedded(scene, options_.torso_lift));
  } else {
    simulator_ = std::make_unique<const FetchSimulator>(
        LoadMjcfFromFile(options_.model_path), scene, options_.torso_lift,
        "MJCF file \"" + options_.model_path + "\"");
  }
  // A model whose start state is already broken fails here rather than in the first query.
  MjDataPtr probe = simulator_->MakeData();
  simulator_->Reset(probe.get());
}

FetchDomain::~FetchDomain() = default;

std::vector<std::string> FetchDomain::FeatureNames() const { return {"goal", "table", "obstacle"}; }

void FetchDomain::ScenarioBounds(VecRef lower, VecRef upper) const {
  if (lower.size() != 0 || upper.size() != 0) {
    throw std::invalid_argument("fetch: ScenarioBounds takes empty vectors (ScenarioDim() == 0)");
  }
}

void FetchDomain::ControlBounds(VecRef lower, VecRef upper) const {
  if (lower.size() != ControlDim() || upper.size() != ControlDim()) {
    throw std::invalid_argument("fetch: ControlBounds vectors must have size " +
                                std::to_string(ControlDim()));
  }
  lower.setConstant(-1.0);
  upper.setConstant(1.0);
}

std::unique_ptr<DomainWorkspace> FetchDomain::MakeWorkspace() const {
  return std::make_unique<Workspace>(*this);
}

FetchDomain::Workspace& FetchDomain::CheckedWorkspace(DomainWorkspace& workspace) const {
  auto* ws = dynamic_cast<Workspace*>(&workspace);
  if (ws == nullptr || ws->owner != this) {
    throw std::invalid_argument(
        "fetch: the workspace was not made by this FetchDomain's MakeWorkspace()");
  }
  return *ws;
}

void FetchDomain::CheckInputs(const ConstVecRef& scenario, const ConstVecRef& controls) const {
  if (scenario.size() != 0) {
    throw std::invalid_argument("fetch: scenario must be empty (ScenarioDim() == 0), got size " +
                                std::to_string(scenario.size()));
  }
  if (controls.size() != ControlDim()) {
    throw std::invalid_argument("fetch: controls has size " + std::to_string(controls.size()) +
                                ", expected " + std::to_string(ControlDim()));
  }
  CheckFinite(controls);
}

void FetchDomain::CheckFinite(const ConstVecRef& controls) const {
  for (Eigen::Index i = 0; i < controls.size(); ++i) {
    if (!std::isfinite(controls[i])) {
      throw std::invalid_argument("fetch: controls[" + std::to_string(i) + "] is not finite");
    }
  }
}

void FetchDomain::BaseRollout(Workspace& ws, const ConstVecRef& controls, bool snapshots) const {
  const FetchSimulator& sim = *simulator_;
  const int per_chunk = StepsPerChunk();
  ws.clipped = controls.cwiseMax(-1.0).cwiseMin(1.0);
  mjData* d = ws.data[0].get();
  sim.Reset(d);
  double state[kState];
  const auto record = [&](int row) {
    sim.ReadState(d, state);
    for (int k = 0; k < kState; ++k) ws.states(row, k) = state[k];
    ws.row_features.col(row) =
        FetchStateFeatures(Eigen::Vector3d(state[7], state[8], state[9]), sim.scene());
  };
  record(0);
  for (int step = 0; step < options_.steps; ++step) {
    const int chunk = step / per_chunk;
    if (snapshots && step % per_chunk == 0) sim.Save(d, &ws.checkpoints[chunk]);
    sim.Step(d, ws.clipped.data() + kAction * chunk);
    record(step + 1);
  }
}

Eigen::Vector3d FetchDomain::SuffixFeatureSum(Workspace& ws, mjData* d, const double* controls,
                                              int chunk) const {
  const FetchSimulator& sim = *simulator_;
  const int per_chunk = StepsPerChunk();
  sim.Restore(ws.checkpoints[chunk], d);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double state[kState];
  for (int step = chunk * per_chunk; step < options_.steps; ++step) {
    sim.Step(d, controls + kAction * (step / per_chunk));
    sim.ReadState(d, state);
    sum += FetchStateFeatures(Eigen::Vector3d(state[7], state[8], state[9]), sim.scene());
  }
  return sum;
}

void FetchDomain::Features(DomainWorkspace& workspace, const ConstVecRef& scenario,
                           const ConstVecRef& controls, VecRef features) const {
  Workspace& ws = CheckedWorkspace(workspace);
  CheckInputs(scenario, controls);
  if (features.size() != kFeatureDim)
    throw std::invalid_argument("fetch: features must have size 3");
  BaseRollout(ws, controls, /*snapshots=*/false);
  features = ws.row_features.rowwise().mean();
}

void FetchDomain::DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef&,
                                         const ConstVecRef& controls, VecRef features, MatRef,
                                         MatRef d_controls) const {
  Workspace& ws = CheckedWorkspace(workspace);
  CheckFinite(controls);  // Domain::FeaturesAndJacobians checked the sizes
  BaseRollout(ws, controls, /*snapshots=*/true);
  features = ws.row_features.rowwise().mean();

  // Suffix sums of the base rollout's rows that each chunk's perturbation can change, so a
  // difference subtracts sums of the same rows in the same order.
  const int per_chunk = StepsPerChunk();
  const int rows = options_.steps + 1;
  for (int c = 0; c < options_.chunks; ++c) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int r = c * per_chunk + 1; r < rows; ++r) sum += ws.row_features.col(r);
    ws.base_suffix[c] = sum;
  }

  const bool central = options_.fd_scheme == FetchOptions::FdScheme::kCentral;
  const double h = options_.fd_step;
  // Columns are pulled in index order, which is chunk order: a chunk-c column costs (chunks - c)
  // chunks, so the longest go first and the lanes balance.
  ParallelFor(static_cast<int>(ws.data.size()), ControlDim(), [&](int j, int lane) {
    Eigen::VectorXd& u = ws.perturbed[lane];
    u = ws.clipped;
    const int chunk = j / kAction;
    mjData* d = ws.data[lane].get();
    const double x = controls[j];
    const bool up_ok = x + h <= 1.0, down_ok = x - h >= -1.0;
    Eigen::Vector3d derivative;
    if (central && up_ok && down_ok) {
      u[j] = x + h;
      const Eigen::Vector3d plus = SuffixFeatureSum(ws, d, u.data(), chunk);
      u[j] = x - h;
      const Eigen::Vector3d minus = SuffixFeatureSum(ws, d, u.data(), chunk);
      derivative = (plus - minus) / (2.0 * h);
    } else {
      const double step = up_ok ? h : -h;  // one-sided inward at the upper bound
      u[j] = std::clamp(x + step, -1.0, 1.0);
      derivative = (SuffixFeatureSum(ws, d, u.data(), chunk) - ws.base_suffix[chunk]) / step;
    }
    d_controls.col(j) = derivative / rows;
  });
}

Trajectory FetchDomain::Rollout(DomainWorkspace& workspace, const ConstVecRef& scenario,
                                const ConstVecRef& controls) const {
  Workspace& ws = CheckedWorkspace(workspace);
  CheckInputs(scenario, controls);
  BaseRollout(ws, controls, /*snapshots=*/false);
  Trajectory t;
  t.domain = Name();
  t.scenario = Eigen::VectorXd(0);
  t.controls = controls;
  t.states = ws.states;
  t.features = ws.row_features.rowwise().mean();
  return t;
}

nlohmann::json FetchDomain::ViewerJson(const Trajectory& trajectory) const {
  if (trajectory.states.cols() != kState || trajectory.states.rows() < 1) {
    throw std::invalid_argument(
        "fetch ViewerJson: trajectory.states must be N x 10 with N >= 1, got " +
        std::to_string(trajectory.states.rows()) + " x " +
        std::to_string(trajectory.states.cols()));
  }
  if (!trajectory.domain.empty() && trajectory.domain != Name()) {
    throw std::invalid_argument("fetch ViewerJson: trajectory.domain is \"" + trajectory.domain +
                                "\", not \"fetch\"");
  }
  nlohmann::json path = nlohmann::json::array(), joints = nlohmann::json::array();
  for (Eigen::Index r = 0; r < trajectory.states.rows(); ++r) {
    const auto row = trajectory.states.row(r);
    path.push_back({row[7], row[8], row[9]});
    nlohmann::json q = nlohmann::json::array();
    for (int k = 0; k < FetchSimulator::kArmJoints; ++k) q.push_back(row[k]);
    joints.push_back(q);
  }
  const FetchScene& scene = simulator_->scene();
  nlohmann::json boxes = nlohmann::json::array();
  const auto box = [&](const char* name, const FetchBox& b) {
    boxes.push_back(
        {{"name", name}, {"center", Vec3Json(b.center)}, {"half_size", Vec3Json(b.half_size)}});
  };
  box("table", scene.table);
  box("obstacle", scene.obstacle);
  box("goal", scene.goal);
  nlohmann::json names = nlohmann::json::array();
  for (const char* name : FetchSimulator::ArmJointNames()) names.push_back(name);
  return nlohmann::json{{"domain", Name()},
                        {"scene", scene.name},
                        {"dt", simulator_->ControlStepSeconds()},
                        {"gripper_path", path},
                        {"arm_joints", joints},
                        {"joint_names", names},
                        {"boxes", boxes},
                        {"arm", ArmLinksJson(*simulator_, trajectory.states)}};
}

std::unique_ptr<Domain> MakeFetchDomain(const nlohmann::json& options) {
  return std::make_unique<FetchDomain>(FetchOptionsFromJson(options));
}

}  // namespace dempref
