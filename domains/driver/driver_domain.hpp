#pragma once
// Driver (reference facts §2): the robot car and one other car on a three-lane road, explicit Euler
// dynamics, four features summed over the stored states, analytic derivatives.
//
// State of one car: (px, py, θ, v). Stored state row: agent (4) then other car (4).
// Scenario variables: agent initial state (4), other car initial state (4), other car controls
// (2 per step). Controls: the agent's (steer, acceleration) per step, in [-1, 1].

#include <Eigen/Core>
#include <string>

#include "domains/domain.hpp"

namespace dempref {

struct DriverOptions {
  int steps = 10;                   // stored states (queries 10, demonstrations 50)
  bool store_initial_state = true;  // queries store x0..x_{T-1}; demonstrations store x1..x_T
  double dt = 0.1;                  // seconds per step
  double friction = 1.0;

  bool IsValid(std::string* why) const;
  nlohmann::json ToJson() const;
  // Missing keys keep their defaults; throws std::invalid_argument naming an unknown key or a bad
  // value under `path`.
  static DriverOptions FromJson(const nlohmann::json& json,
                                const std::string& path = "driver_options");
  // The 50-step, x1..x50 horizon the reference's demonstrations use.
  static DriverOptions Demonstration();
};

using CarState = Eigen::Vector4d;

// Lane centres the lane feature measures against (three lanes of width 0.17).
inline constexpr double kDriverLaneCentres[3] = {-0.17, 0.0, 0.17};

// One Euler step of one car; when a/b are not null, they get ∂x'/∂x (4x4) and ∂x'/∂u (4x2).
CarState DriverCarStep(const CarState& x, const Eigen::Vector2d& u, double dt, double friction,
                       Eigen::Matrix4d* a = nullptr, Eigen::Matrix<double, 4, 2>* b = nullptr);

// The four per-state features (lane, speed, heading, collision) of the agent state given the other
// car's; when not null, d_agent / d_other get ∂φ/∂agent and ∂φ/∂other (4x4 each).
Eigen::Vector4d DriverStateFeatures(const CarState& agent, const CarState& other,
                                    Eigen::Matrix4d* d_agent = nullptr,
                                    Eigen::Matrix4d* d_other = nullptr);

class DriverDomain final : public Domain {
 public:
  explicit DriverDomain(DriverOptions options);

  std::string Name() const override { return "driver"; }
  int FeatureDim() const override { return 4; }
  std::vector<std::string> FeatureNames() const override;
  int ScenarioDim() const override { return 8 + 2 * options_.steps; }
  int ControlDim() const override { return 2 * options_.steps; }
  int StateDim() const override { return 8; }
  void ScenarioBounds(VecRef lower, VecRef upper) const override;
  void ControlBounds(VecRef lower, VecRef upper) const override;
  Eigen::VectorXd DefaultScenario() const override;
  std::unique_ptr<DomainWorkspace> MakeWorkspace() const override;
  void Features(DomainWorkspace& workspace, const ConstVecRef& scenario,
                const ConstVecRef& controls, VecRef features) const override;
  Trajectory Rollout(DomainWorkspace& workspace, const ConstVecRef& scenario,
                     const ConstVecRef& controls) const override;
  nlohmann::json ViewerJson(const Trajectory& trajectory) const override;
  nlohmann::json Options() const override { return options_.ToJson(); }
  nlohmann::json DemonstrationOptions() const override;
  // The demonstration's steps 15..24 (reference trim start 15), re-simulated from its state x15
  // with controls u15.. (fixing the reference's off-by-one between stored states and controls).
  Trajectory IncumbentFromDemonstration(DomainWorkspace& workspace,
                                        const Trajectory& demonstration) const override;

  const DriverOptions& options() const { return options_; }

  // The scenario of a given start: both cars' states and the other car's controls from step 0.
  Eigen::VectorXd MakeScenario(const CarState& agent, const CarState& other,
                               const Eigen::Ref<const Eigen::VectorXd>& other_controls) const;

  // First step of the demonstration trimmed into the IC incumbent.
  static constexpr int kIncumbentTrimStart = 15;

 private:
  // Analytic: the sensitivities of both cars' states are carried forward step by step.
  void DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                              const ConstVecRef& controls, VecRef features, MatRef d_scenario,
                              MatRef d_controls) const override;
  void CheckSizes(const ConstVecRef& scenario, const ConstVecRef& controls) const;
  // Simulates both cars; fills states (steps x 8) and returns the summed features.
  Eigen::Vector4d Simulate(const ConstVecRef& scenario, const ConstVecRef& controls,
                           Eigen::MatrixXd* states) const;

  DriverOptions options_;
};

std::unique_ptr<Domain> MakeDriverDomain(const nlohmann::json& options);

}  // namespace dempref
