#include "domains/driver/driver_domain.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "common/json_option.hpp"
#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Query scenario box (reference facts §2, the same as driving-preferences' xB).
const CarState kStateLower(-0.15, -0.1, 0.4 * kPi, 0.0);
const CarState kStateUpper(0.15, 0.2, 0.6 * kPi, 1.0);
// The demonstration world (world_0): robot in the middle lane, the other car 0.4 ahead on the
// right.
const CarState kDefaultAgent(0.0, -0.4, kPi / 2, 0.4);
const CarState kDefaultOther(0.17, 0.0, kPi / 2, 0.4);

// Forward sensitivities of one car's state to its initial state and its controls.
struct CarSensitivity {
  Eigen::Matrix4d d_initial;
  Eigen::Matrix<double, 4, Eigen::Dynamic> d_controls;
  void Reset(int num_controls) {
    d_initial.setIdentity();
    d_controls.setZero(4, num_controls);
  }
  void Step(const Eigen::Matrix4d& a, const Eigen::Matrix<double, 4, 2>& b, int step) {
    d_initial = a * d_initial;
    // Only the columns of earlier steps are non-zero.
    d_controls.leftCols(2 * step) = a * d_controls.leftCols(2 * step);
    d_controls.middleCols<2>(2 * step) = b;
  }
};

class DriverWorkspace final : public DomainWorkspace {
 public:
  CarSensitivity agent;
  CarSensitivity other;
};

}  // namespace

namespace {

const JsonFields<DriverOptions>& DriverOptionsFields() {
  static const JsonFields<DriverOptions> fields =
      JsonFields<DriverOptions>("driver_options")
          .Integer("steps", &DriverOptions::steps, 1, 100000)
          .Flag("store_initial_state", &DriverOptions::store_initial_state)
          .Number("dt", &DriverOptions::dt, Interval::Above(0.0))
          .Number("friction", &DriverOptions::friction, Interval::AtLeast(0.0));
  return fields;
}

}  // namespace

bool DriverOptions::IsValid(std::string* why) const {
  return DriverOptionsFields().Check(*this, why);
}

nlohmann::json DriverOptions::ToJson() const { return DriverOptionsFields().ToJson(*this); }

DriverOptions DriverOptions::FromJson(const nlohmann::json& json, const std::string& path) {
  return DriverOptionsFields().FromJson(json, path);
}

DriverOptions DriverOptions::Demonstration() {
  DriverOptions o;
  o.steps = 50;
  o.store_initial_state = false;
  return o;
}

CarState DriverCarStep(const CarState& x, const Eigen::Vector2d& u, double dt, double friction,
                       Eigen::Matrix4d* a, Eigen::Matrix<double, 4, 2>* b) {
  const double c = std::cos(x[2]), s = std::sin(x[2]), v = x[3];
  CarState next(x[0] + dt * v * c, x[1] + dt * v * s, x[2] + dt * v * u[0],
                x[3] + dt * (u[1] - friction * v));
  if (a) {
    *a << 1, 0, -dt * v * s, dt * c,  //
        0, 1, dt * v * c, dt * s,     //
        0, 0, 1, dt * u[0],           //
        0, 0, 0, 1 - dt * friction;
  }
  if (b) {
    *b << 0, 0,     //
        0, 0,       //
        dt * v, 0,  //
        0, dt;
  }
  return next;
}

Eigen::Vector4d DriverStateFeatures(const CarState& agent, const CarState& other,
                                    Eigen::Matrix4d* d_agent, Eigen::Matrix4d* d_other) {
  double best = std::numeric_limits<double>::infinity();
  double best_offset = 0.0;
  for (double centre : kDriverLaneCentres) {
    const double offset = agent[0] - centre;
    if (offset * offset < best) {
      best = offset * offset;
      best_offset = offset;
    }
  }
  const double lane = std::exp(-30.0 * best);
  const double dx = agent[0] - other[0], dy = agent[1] - other[1];
  const double closeness = std::exp(-(14.0 * dx * dx + 6.0 * dy * dy));
  Eigen::Vector4d phi(lane, -0.25 * (agent[3] + 1.0) * (agent[3] + 1.0), std::sin(agent[2]),
                      closeness - 1.0);
  if (d_agent) {
    d_agent->setZero();
    (*d_agent)(0, 0) = lane * -60.0 * best_offset;
    (*d_agent)(1, 3) = -0.5 * (agent[3] + 1.0);
    (*d_agent)(2, 2) = std::cos(agent[2]);
    (*d_agent)(3, 0) = closeness * -28.0 * dx;
    (*d_agent)(3, 1) = closeness * -12.0 * dy;
  }
  if (d_other) {
    d_other->setZero();
    (*d_other)(3, 0) = closeness * 28.0 * dx;
    (*d_other)(3, 1) = closeness * 12.0 * dy;
  }
  return phi;
}

DriverDomain::DriverDomain(DriverOptions options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("driver options: " + why);
}

std::vector<std::string> DriverDomain::FeatureNames() const {
  return {"lane", "speed", "heading", "collision"};
}

void DriverDomain::ScenarioBounds(VecRef lower, VecRef upper) const {
  lower.head<4>() = kStateLower;
  lower.segment<4>(4) = kStateLower;
  upper.head<4>() = kStateUpper;
  upper.segment<4>(4) = kStateUpper;
  lower.tail(2 * options_.steps).setConstant(-1.0);
  upper.tail(2 * options_.steps).setConstant(1.0);
}

void DriverDomain::ControlBounds(VecRef lower, VecRef upper) const {
  lower.setConstant(-1.0);
  upper.setConstant(1.0);
}

Eigen::VectorXd DriverDomain::MakeScenario(
    const CarState& agent, const CarState& other,
    const Eigen::Ref<const Eigen::VectorXd>& other_controls) const {
  if (other_controls.size() != 2 * options_.steps) {
    throw std::invalid_argument("driver: other car controls have " +
                                std::to_string(other_controls.size()) + " values, need " +
                                std::to_string(2 * options_.steps));
  }
  Eigen::VectorXd scenario(ScenarioDim());
  scenario << agent, other, other_controls;
  return scenario;
}

Eigen::VectorXd DriverDomain::DefaultScenario() const {
  return MakeScenario(kDefaultAgent, kDefaultOther, Eigen::VectorXd::Zero(2 * options_.steps));
}

std::unique_ptr<DomainWorkspace> DriverDomain::MakeWorkspace() const {
  auto ws = std::make_unique<DriverWorkspace>();
  ws->agent.Reset(ControlDim());
  ws->other.Reset(ControlDim());
  return ws;
}

void DriverDomain::CheckSizes(const ConstVecRef& scenario, const ConstVecRef& controls) const {
  if (scenario.size() != ScenarioDim() || controls.size() != ControlDim()) {
    throw std::invalid_argument("driver: scenario/controls have " +
                                std::to_string(scenario.size()) + "/" +
                                std::to_string(controls.size()) + " values, need " +
                                std::to_string(ScenarioDim()) + "/" + std::to_string(ControlDim()));
  }
}

Eigen::Vector4d DriverDomain::Simulate(const ConstVecRef& scenario, const ConstVecRef& controls,
                                       Eigen::MatrixXd* states) const {
  const int offset = options_.store_initial_state ? 0 : 1;
  CarState agent = scenario.head<4>(), other = scenario.segment<4>(4);
  Eigen::Vector4d phi = Eigen::Vector4d::Zero();
  if (states) states->resize(options_.steps, 8);
  for (int t = 0; t < options_.steps + offset; ++t) {
    if (t >= offset) {
      phi += DriverStateFeatures(agent, other);
      if (states) states->row(t - offset) << agent.transpose(), other.transpose();
    }
    if (t + 1 < options_.steps + offset) {
      agent = DriverCarStep(agent, controls.segment<2>(2 * t), options_.dt, options_.friction);
      other = DriverCarStep(other, scenario.segment<2>(8 + 2 * t), options_.dt, options_.friction);
    }
  }
  return phi;
}

void DriverDomain::Features(DomainWorkspace&, const ConstVecRef& scenario,
                            const ConstVecRef& controls, VecRef features) const {
  CheckSizes(scenario, controls);
  features = Simulate(scenario, controls, nullptr);
}

void DriverDomain::DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                                          const ConstVecRef& controls, VecRef features,
                                          MatRef d_scenario, MatRef d_controls) const {
  auto& ws = static_cast<DriverWorkspace&>(workspace);
  const int offset = options_.store_initial_state ? 0 : 1;
  const int n = ControlDim();
  ws.agent.Reset(n);
  ws.other.Reset(n);
  d_scenario.setZero();
  d_controls.setZero();
  CarState agent = scenario.head<4>(), other = scenario.segment<4>(4);
  Eigen::Vector4d phi = Eigen::Vector4d::Zero();
  Eigen::Matrix4d g_agent, g_other, a;
  Eigen::Matrix<double, 4, 2> b;
  for (int t = 0; t < options_.steps + offset; ++t) {
    if (t >= offset) {
      phi += DriverStateFeatures(agent, other, &g_agent, &g_other);
      d_scenario.leftCols<4>().noalias() += g_agent * ws.agent.d_initial;
      d_scenario.middleCols<4>(4).noalias() += g_other * ws.other.d_initial;
      d_scenario.rightCols(n).leftCols(2 * t).noalias() +=
          g_other * ws.other.d_controls.leftCols(2 * t);
      d_controls.leftCols(2 * t).noalias() += g_agent * ws.agent.d_controls.leftCols(2 * t);
    }
    if (t + 1 < options_.steps + offset) {
      agent =
          DriverCarStep(agent, controls.segment<2>(2 * t), options_.dt, options_.friction, &a, &b);
      ws.agent.Step(a, b, t);
      other = DriverCarStep(other, scenario.segment<2>(8 + 2 * t), options_.dt, options_.friction,
                            &a, &b);
      ws.other.Step(a, b, t);
    }
  }
  features = phi;
}

Trajectory DriverDomain::Rollout(DomainWorkspace&, const ConstVecRef& scenario,
                                 const ConstVecRef& controls) const {
  CheckSizes(scenario, controls);
  Trajectory t;
  t.domain = Name();
  t.scenario = scenario;
  t.controls = controls;
  t.features = Simulate(scenario, controls, &t.states);
  return t;
}

nlohmann::json DriverDomain::ViewerJson(const Trajectory& trajectory) const {
  nlohmann::json agent = nlohmann::json::array(), other = nlohmann::json::array();
  for (Eigen::Index r = 0; r < trajectory.states.rows(); ++r) {
    const auto s = trajectory.states.row(r);
    agent.push_back({{"x", s[0]}, {"y", s[1]}, {"heading", s[2]}, {"speed", s[3]}});
    other.push_back({{"x", s[4]}, {"y", s[5]}, {"heading", s[6]}, {"speed", s[7]}});
  }
  return {{"domain", Name()},
          {"dt", options_.dt},
          {"lane_centres", {kDriverLaneCentres[0], kDriverLaneCentres[1], kDriverLaneCentres[2]}},
          {"lane_width", 0.17},
          // The road's outer edges: the outer lanes' far sides.
          {"road_edges", {kDriverLaneCentres[0] - 0.085, kDriverLaneCentres[2] + 0.085}},
          {"car_size", {0.1, 0.05}},
          {"agent", agent},
          {"other", other},
          {"features", VectorToJson(trajectory.features)}};
}

nlohmann::json DriverDomain::DemonstrationOptions() const {
  DriverOptions demo = DriverOptions::Demonstration();
  demo.dt = options_.dt;
  demo.friction = options_.friction;
  return demo.ToJson();
}

Trajectory DriverDomain::IncumbentFromDemonstration(DomainWorkspace& workspace,
                                                    const Trajectory& demonstration) const {
  // Re-simulate the demonstration to its step `start` (its scenario holds both cars' x0 and the
  // other car's controls), then take the next `steps` controls from there.
  const Eigen::Index demo_steps = demonstration.controls.size() / 2;
  if (demonstration.scenario.size() != 8 + 2 * demo_steps || demo_steps < options_.steps) {
    throw std::invalid_argument(
        "driver: a demonstration needs >= " + std::to_string(options_.steps) +
        " steps and a scenario of 8 + 2 x steps values to make an incumbent");
  }
  const int start =
      static_cast<int>(std::min<Eigen::Index>(kIncumbentTrimStart, demo_steps - options_.steps));
  CarState agent = demonstration.scenario.head<4>(), other = demonstration.scenario.segment<4>(4);
  for (int t = 0; t < start; ++t) {
    agent = DriverCarStep(agent, demonstration.controls.segment<2>(2 * t), options_.dt,
                          options_.friction);
    other = DriverCarStep(other, demonstration.scenario.segment<2>(8 + 2 * t), options_.dt,
                          options_.friction);
  }
  return Rollout(
      workspace,
      MakeScenario(agent, other, demonstration.scenario.segment(8 + 2 * start, ControlDim())),
      demonstration.controls.segment(2 * start, ControlDim()));
}

std::unique_ptr<Domain> MakeDriverDomain(const nlohmann::json& options) {
  return std::make_unique<DriverDomain>(DriverOptions::FromJson(options));
}

}  // namespace dempref
