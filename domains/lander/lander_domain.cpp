#include "domains/lander/lander_domain.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <sstream>
#include <stdexcept>

#include "common/json_option.hpp"
#include "common/parallel_for.hpp"

namespace dempref {
namespace {

using StateRows =
    Eigen::Matrix<double, Eigen::Dynamic, LanderWorld::kObservationSize, Eigen::RowMajor>;
constexpr int kFeatureDim = 4;
constexpr int kObs = LanderWorld::kObservationSize;

// The one feature formula, shared by rollouts and LanderFeatures() so both round identically.
Eigen::Vector4d FeaturesOfRows(const double* rows, int n, bool mask_bug) {
  double distance = 0.0;
  double angle = 0.0;
  double velocity = 0.0;
  // The reference writes `i > len(states) // 5`; its len() counted agents (1), hence the bug.
  const int last_masked = mask_bug ? 0 : n / 5;
  for (int i = 0; i < n; ++i) {
    const double* s = rows + static_cast<std::ptrdiff_t>(kObs) * i;
    distance += -15.0 * std::exp(-std::sqrt(s[0] * s[0] + s[1] * s[1]));
    angle += 15.0 * std::exp(-std::abs(s[4]));
    if (i > last_masked) velocity += -10.0 * std::exp(-std::sqrt(s[2] * s[2] + s[3] * s[3]));
  }
  const double* last = rows + static_cast<std::ptrdiff_t>(kObs) * (n - 1);
  Eigen::Vector4d phi;
  phi << distance / n, angle / n, velocity / n,
      -30.0 * std::exp(-std::sqrt(last[0] * last[0] + last[1] * last[1]));
  return phi;
}

struct RunResult {
  int states = 0;  // stored states s0..s_{states-1}
  LanderTermination termination = LanderTermination::kRunning;
};

// Continues an episode whose world has taken `t0` steps after reset (rows 0..t0 of `states` filled)
// until done or the horizon. Captures the world at each chunk start when `snapshots` is given.
RunResult Continue(LanderWorld& world, const double* controls, int t0, int steps, int chunk_steps,
                   StateRows& states, std::vector<LanderWorldSnapshot>* snapshots) {
  for (int t = t0; t < steps; ++t) {
    const int chunk = t / chunk_steps;
    if (snapshots != nullptr && t % chunk_steps == 0) world.Capture(&(*snapshots)[chunk]);
    world.Step(controls[2 * chunk], controls[2 * chunk + 1]);
    world.Observe(states.row(t + 1).data());
    const LanderTermination termination = world.Termination();
    if (termination != LanderTermination::kRunning) return {t + 2, termination};
  }
  return {steps + 1, LanderTermination::kRunning};
}

const JsonFields<LanderOptions>& LanderOptionsFields() {
  using O = LanderOptions;
  static const JsonFields<O> fields =
      JsonFields<O>("lander_options")
          .Integer("seed", &O::seed)
          .Integer("chunks", &O::chunks, 1, LanderConstants::kMaxEpisodeSteps)
          .Integer("steps", &O::steps, 1, LanderConstants::kMaxEpisodeSteps)
          .Flag("reproduce_velocity_mask_bug", &O::reproduce_velocity_mask_bug)
          .Integer("jacobian_threads", &O::jacobian_threads, 1, 256)
          .Choice("fd_scheme", &O::fd_scheme,
                  {{"central", O::FdScheme::kCentral}, {"forward", O::FdScheme::kForward}})
          .Number("fd_step", &O::fd_step, Interval::AboveUpTo(0.0, 0.5))
          .Choice("jacobian_restart", &O::jacobian_restart,
                  {{"snapshot", O::JacobianRestart::kSnapshot},
                   {"replay", O::JacobianRestart::kReplay}});
  return fields;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Options

bool LanderOptions::IsValid(std::string* why) const {
  if (!LanderOptionsFields().Check(*this, why)) return false;
  if (steps % chunks != 0) {
    if (why != nullptr) {
      *why = "steps (" + std::to_string(steps) + ") must be a multiple of chunks (" +
             std::to_string(chunks) + ")";
    }
    return false;
  }
  return true;
}

LanderOptions LanderOptionsFromJson(const nlohmann::json& json, const std::string& path) {
  const LanderOptions o = LanderOptionsFields().FromJson(json, path);
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument(path + ": " + why);
  return o;
}

nlohmann::json LanderOptionsToJson(const LanderOptions& o) {
  return LanderOptionsFields().ToJson(o);
}

Eigen::Vector4d LanderFeatures(const Eigen::MatrixXd& states, bool reproduce_velocity_mask_bug) {
  if (states.rows() < 1 || states.cols() != kObs) {
    throw std::invalid_argument("LanderFeatures: states must be N x 8 with N >= 1, got " +
                                std::to_string(states.rows()) + " x " +
                                std::to_string(states.cols()));
  }
  const StateRows rows = states;
  return FeaturesOfRows(rows.data(), static_cast<int>(rows.rows()), reproduce_velocity_mask_bug);
}

// ---------------------------------------------------------------------------------------------
// Workspace

// The immutable part shared by the domain and its workspaces: the scenario and the world right
// after reset() (whose first step is costly: the legs start outside their joint limits, so the
// position solver runs all 60 iterations), which every rollout restores instead of rebuilding and
// resetting.
struct LanderDomain::Model {
  LanderScenario scenario;
  LanderWorldSnapshot after_reset;
};

// One perturbed rollout: control `column` set to `value`, result into task_features.col(slot).
struct LanderDomain::Task {
  int column = 0;
  double value = 0.0;
};

// One Jacobian column: the task slots of its upper and lower points and their control values.
struct LanderDomain::Column {
  int hi = -1;  // task slot of the upper point, -1: the base point
  int lo = -1;
  double hi_value = 0.0;
  double lo_value = 0.0;
};

class LanderDomain::Workspace final : public DomainWorkspace {
 public:
  // What one Jacobian lane owns; nothing in it is shared while the lanes run.
  struct Lane {
    std::unique_ptr<LanderWorld> world;  // restore target, built once
    StateRows states;
    Eigen::VectorXd controls;
  };

  Workspace(std::shared_ptr<const Model> model, const LanderOptions& options)
      : model_(std::move(model)), world_(std::make_unique<LanderWorld>(model_->scenario)) {
    states_.resize(options.steps + 1, kObs);
    snapshots_.resize(options.chunks);
    lanes_.resize(options.jacobian_threads);
    for (Lane& lane : lanes_) {
      lane.world = std::make_unique<LanderWorld>(model_->scenario);
      lane.states.resize(options.steps + 1, kObs);
      lane.controls.resize(2 * options.chunks);
    }
    tasks_.reserve(4 * options.chunks);
    columns_.reserve(2 * options.chunks);
    task_features_.resize(kFeatureDim, 4 * options.chunks);
  }

  std::shared_ptr<const Model> model_;  // keeps the worlds' scenario alive
  std::unique_ptr<LanderWorld> world_;  // full rollouts restore the reset state into it
  StateRows states_;
  std::vector<LanderWorldSnapshot> snapshots_;
  std::vector<Lane> lanes_;
  std::vector<Task> tasks_;
  std::vector<Column> columns_;
  Eigen::MatrixXd task_features_;
};

// ---------------------------------------------------------------------------------------------
// Domain

LanderDomain::LanderDomain(const LanderOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("lander options: " + why);
  auto model = std::make_shared<Model>();
  model->scenario = MakeLanderScenario(options_.seed, options_.steps);
  LanderWorld world(model->scenario);
  world.Step(0.0, 0.0);  // reset()'s zero-action step; its done flag is ignored, as in gym
  world.Capture(&model->after_reset);
  model_ = std::move(model);
}

LanderDomain::~LanderDomain() = default;

const LanderScenario& LanderDomain::scenario() const { return model_->scenario; }

std::vector<std::string> LanderDomain::FeatureNames() const {
  return {"distance_to_pad", "angle", "velocity", "final_distance"};
}

void LanderDomain::ScenarioBounds(VecRef lower, VecRef upper) const {
  if (lower.size() != 0 || upper.size() != 0) {
    throw std::invalid_argument("lander: ScenarioBounds takes empty vectors (ScenarioDim() == 0)");
  }
}

void LanderDomain::ControlBounds(VecRef lower, VecRef upper) const {
  if (lower.size() != ControlDim() || upper.size() != ControlDim()) {
    throw std::invalid_argument("lander: ControlBounds vectors must have size " +
                                std::to_string(ControlDim()));
  }
  lower.setConstant(-1.0);
  upper.setConstant(1.0);
}

std::unique_ptr<DomainWorkspace> LanderDomain::MakeWorkspace() const {
  return std::make_unique<Workspace>(model_, options_);
}

LanderDomain::Workspace& LanderDomain::CheckedWorkspace(DomainWorkspace& workspace) const {
  auto* ws = dynamic_cast<Workspace*>(&workspace);
  if (ws == nullptr || ws->model_ != model_) {
    throw std::invalid_argument(
        "lander: the workspace was not made by this LanderDomain's MakeWorkspace()");
  }
  return *ws;
}

void LanderDomain::CheckInputs(const ConstVecRef& scenario, const ConstVecRef& controls) const {
  if (scenario.size() != 0) {
    throw std::invalid_argument("lander: scenario must be empty (ScenarioDim() == 0), got size " +
                                std::to_string(scenario.size()));
  }
  if (controls.size() != ControlDim()) {
    throw std::invalid_argument("lander: controls has size " + std::to_string(controls.size()) +
                                ", expected " + std::to_string(ControlDim()) + " (2 per chunk)");
  }
  CheckFinite(controls);
}

void LanderDomain::CheckFinite(const ConstVecRef& controls) const {
  for (Eigen::Index i = 0; i < controls.size(); ++i) {
    if (!std::isfinite(controls[i])) {
      throw std::invalid_argument("lander: controls[" + std::to_string(i) + "] is not finite");
    }
  }
}

int LanderDomain::FullRollout(Workspace& ws, const double* controls, bool capture,
                              LanderTermination* termination) const {
  ws.world_->Restore(model_->after_reset);
  ws.world_->Observe(ws.states_.row(0).data());
  const RunResult r =
      Continue(*ws.world_, controls, 0, options_.steps, options_.steps / options_.chunks,
               ws.states_, capture ? &ws.snapshots_ : nullptr);
  if (termination != nullptr) *termination = r.termination;
  return r.states;
}

void LanderDomain::Features(DomainWorkspace& workspace, const ConstVecRef& scenario,
                            const ConstVecRef& controls, VecRef features) const {
  CheckInputs(scenario, controls);
  if (features.size() != kFeatureDim)
    throw std::invalid_argument("lander: features must have size 4");
  Workspace& ws = CheckedWorkspace(workspace);
  const int n = FullRollout(ws, controls.data(), false, nullptr);
  features = FeaturesOfRows(ws.states_.data(), n, options_.reproduce_velocity_mask_bug);
}

void LanderDomain::DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef&,
                                          const ConstVecRef& controls, VecRef features, MatRef,
                                          MatRef d_controls) const {
  CheckFinite(controls);  // Domain::FeaturesAndJacobians checked the sizes
  Workspace& ws = CheckedWorkspace(workspace);
  const ConstVecRef& u = controls;  // Ref<const VectorXd> is contiguous
  const int chunk_steps = options_.steps / options_.chunks;
  const bool snapshot = options_.jacobian_restart == LanderOptions::JacobianRestart::kSnapshot;
  const bool mask_bug = options_.reproduce_velocity_mask_bug;

  const int base_states = FullRollout(ws, u.data(), snapshot, nullptr);
  const Eigen::Vector4d base = FeaturesOfRows(ws.states_.data(), base_states, mask_bug);
  features = base;
  d_controls.setZero();

  // A chunk that starts at or after the last step taken never acts, so its columns are exactly 0.
  const int env_steps = base_states - 1;
  const int active_chunks = std::min(options_.chunks, (env_steps + chunk_steps - 1) / chunk_steps);
  const double h = options_.fd_step;
  ws.columns_.assign(2 * active_chunks, Column{});
  ws.tasks_.clear();
  for (int j = 0; j < 2 * active_chunks; ++j) {
    Column& c = ws.columns_[j];
    const bool up_ok = u[j] + h <= 1.0;
    const bool down_ok = u[j] - h >= -1.0;
    const bool central = options_.fd_scheme == LanderOptions::FdScheme::kCentral;
    c.hi_value = u[j];
    c.lo_value = u[j];
    if (up_ok) {
      c.hi_value = u[j] + h;
      c.hi = static_cast<int>(ws.tasks_.size());
      ws.tasks_.push_back({j, c.hi_value});
    }
    if (!up_ok || (central && down_ok)) {
      c.lo_value = u[j] - h;
      c.lo = static_cast<int>(ws.tasks_.size());
      ws.tasks_.push_back({j, c.lo_value});
    }
  }

  // Tasks are in chunk order, longest suffix first, and pulled one at a time: the lanes balance.
  ParallelFor(static_cast<int>(ws.lanes_.size()), static_cast<int>(ws.tasks_.size()),
              [&](int k, int lane_index) {
                Workspace::Lane& lane = ws.lanes_[lane_index];
                const Task& task = ws.tasks_[k];
                lane.controls = u;
                lane.controls[task.column] = task.value;
                const int chunk = task.column / 2;
                int n = 0;
                if (snapshot) {
                  const int t0 = chunk * chunk_steps;
                  lane.world->Restore(ws.snapshots_[chunk]);
                  lane.states.topRows(t0 + 1) = ws.states_.topRows(t0 + 1);
                  n = Continue(*lane.world, lane.controls.data(), t0, options_.steps, chunk_steps,
                               lane.states, nullptr)
                          .states;
                } else {
                  LanderWorld world(model_->scenario);  // built and reset from nothing
                  world.Step(0.0, 0.0);
                  world.Observe(lane.states.row(0).data());
                  n = Continue(world, lane.controls.data(), 0, options_.steps, chunk_steps,
                               lane.states, nullptr)
                          .states;
                }
                ws.task_features_.col(k) = FeaturesOfRows(lane.states.data(), n, mask_bug);
              });

  for (int j = 0; j < static_cast<int>(ws.columns_.size()); ++j) {
    const Column& c = ws.columns_[j];
    const Eigen::Vector4d f_hi = c.hi >= 0 ? Eigen::Vector4d(ws.task_features_.col(c.hi)) : base;
    const Eigen::Vector4d f_lo = c.lo >= 0 ? Eigen::Vector4d(ws.task_features_.col(c.lo)) : base;
    d_controls.col(j) = (f_hi - f_lo) / (c.hi_value - c.lo_value);
  }
}

LanderRollout LanderDomain::Simulate(DomainWorkspace& workspace,
                                     const ConstVecRef& controls) const {
  CheckInputs(Eigen::VectorXd(0), controls);
  Workspace& ws = CheckedWorkspace(workspace);
  const Eigen::VectorXd u = controls;
  LanderRollout out;
  const int n = FullRollout(ws, u.data(), false, &out.termination);
  Trajectory& t = out.trajectory;
  t.domain = Name();
  t.scenario = Eigen::VectorXd(0);
  t.controls = u;
  t.states = ws.states_.topRows(n);
  t.features = FeaturesOfRows(ws.states_.data(), n, options_.reproduce_velocity_mask_bug);
  return out;
}

Trajectory LanderDomain::Rollout(DomainWorkspace& workspace, const ConstVecRef& scenario,
                                 const ConstVecRef& controls) const {
  CheckInputs(scenario, controls);
  return Simulate(workspace, controls).trajectory;
}

nlohmann::json LanderDomain::ViewerJson(const Trajectory& trajectory) const {
  if (trajectory.domain != Name()) {
    throw std::invalid_argument("lander ViewerJson: trajectory.domain is \"" + trajectory.domain +
                                "\", expected \"lander\"");
  }
  CheckInputs(trajectory.scenario, trajectory.controls);
  using C = LanderConstants;
  const LanderScenario& s = model_->scenario;
  nlohmann::json terrain = nlohmann::json::array();
  for (int i = 0; i < C::kTerrainChunks; ++i) terrain.push_back({s.chunk_x[i], s.smooth_y[i]});

  StateRows states(options_.steps + 1, kObs);
  nlohmann::json frames = nlohmann::json::array();
  LanderWorld world(s);
  auto point = [](const b2Body& body, double x, double y) {
    const b2Vec2 p =
        b2Mul(body.GetTransform(), b2Vec2(static_cast<float>(x), static_cast<float>(y)));
    return nlohmann::json::array({p.x, p.y});
  };
  // The flames of the engines a step fired, as segments from nozzle to tip in world units (length
  // grows with power), so the page draws them without knowing the lander's geometry.
  auto flames = [&](const LanderEngines& e) {
    nlohmann::json out = nlohmann::json::array();
    const b2Body& body = world.lander();
    if (e.main_power > 0.0) {
      const double length = (8.0 + 16.0 * e.main_power) / C::kScale;
      out.push_back({{"engine", "main"},
                     {"power", e.main_power},
                     {"from", point(body, 0.0, -10.0 / C::kScale)},
                     {"to", point(body, 0.0, -10.0 / C::kScale - length)}});
    }
    if (e.side_power > 0.0) {
      // The side engine pushes the lander toward +x (body frame) for a positive action, so its
      // flame leaves on the -x side (LanderWorld::Step).
      const double x = -e.side_direction * 17.0 / C::kScale;
      const double length = (4.0 + 10.0 * e.side_power) / C::kScale;
      out.push_back({{"engine", e.side_direction > 0.0 ? "side_left" : "side_right"},
                     {"power", e.side_power},
                     {"from", point(body, x, -3.0 / C::kScale)},
                     {"to", point(body, x - e.side_direction * length, -3.0 / C::kScale)}});
    }
    return out;
  };
  auto add_frame = [&](int row, const LanderEngines& engines) {
    nlohmann::json hull = nlohmann::json::array();
    for (const auto& v : C::kLanderPolyPx)
      hull.push_back(point(world.lander(), v[0] / C::kScale, v[1] / C::kScale));
    nlohmann::json legs = nlohmann::json::array();
    const double hx = C::kLegWPx / C::kScale;
    const double hy = C::kLegHPx / C::kScale;
    for (int i = 0; i < 2; ++i) {
      const b2Body& leg = world.leg(i);
      legs.push_back(
          {point(leg, -hx, -hy), point(leg, hx, -hy), point(leg, hx, hy), point(leg, -hx, hy)});
    }
    frames.push_back({{"lander", hull},
                      {"legs", legs},
                      {"leg_contact", {states(row, 6) != 0.0, states(row, 7) != 0.0}},
                      {"flames", flames(engines)}});
  };
  world.Step(0.0, 0.0);
  world.Observe(states.row(0).data());
  add_frame(0, LanderEngines{});
  const int chunk_steps = options_.steps / options_.chunks;
  LanderTermination termination = LanderTermination::kRunning;
  int n = options_.steps + 1;
  for (int t = 0; t < options_.steps; ++t) {
    const int chunk = t / chunk_steps;
    const double main_engine = trajectory.controls[2 * chunk];
    const double side_engine = trajectory.controls[2 * chunk + 1];
    world.Step(main_engine, side_engine);
    world.Observe(states.row(t + 1).data());
    add_frame(t + 1, LanderEngines::FromAction(main_engine, side_engine));
    termination = world.Termination();
    if (termination != LanderTermination::kRunning) {
      n = t + 2;
      break;
    }
  }
  const bool matches = trajectory.states.rows() == n && trajectory.states.cols() == kObs &&
                       trajectory.states == Eigen::MatrixXd(states.topRows(n));
  return nlohmann::json{
      {"domain", Name()},
      {"world", {{"width", C::kWorldW}, {"height", C::kWorldH}}},
      {"dt", 1.0 / C::kFps},
      {"terrain", terrain},
      {"helipad", {{"x1", s.helipad_x1}, {"x2", s.helipad_x2}, {"y", s.helipad_y}}},
      {"termination", LanderTerminationName(termination)},
      {"states_match", matches},
      {"frames", frames}};
}

std::unique_ptr<Domain> MakeLanderDomain(const nlohmann::json& options) {
  return std::make_unique<LanderDomain>(LanderOptionsFromJson(options));
}

}  // namespace dempref
