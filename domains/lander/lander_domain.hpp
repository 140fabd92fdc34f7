#pragma once
// Lunar Lander (continuous) on Box2D 2.4.1: the reference's gym 0.10.8 LunarLanderContinuous-v2
// with piecewise-constant controls and the reference's four averaged features (reference facts §3).
// Derivatives are finite differences of whole rollouts; every perturbed rollout restarts from an
// exact Box2D snapshot at the start of the chunk it perturbs, so it equals a rollout from scratch
// bit for bit.

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "domains/domain.hpp"
#include "domains/lander/lander_scenario.hpp"
#include "domains/lander/lander_world.hpp"

namespace dempref {

// Options of a LanderDomain; JSON keys are the member names.
struct LanderOptions {
  enum class FdScheme { kCentral, kForward };
  enum class JacobianRestart { kSnapshot, kReplay };

  // The scenario: terrain, initial force and engine dispersion are those gym 0.10.8 draws after
  // env.seed(seed). 77 is the reference's default scenario (every reference rollout uses it).
  std::uint64_t seed = 77;
  // Piecewise-constant control chunks; each holds (main, side) for steps / chunks env steps.
  int chunks = 10;
  // Horizon in env steps after reset (the rollout stops earlier when gym's done fires); at most
  // 1000, gym's TimeLimit, and a multiple of chunks.
  int steps = 150;
  // false: the velocity feature is 0 on states i <= N/5 (N stored states), as the reference
  // intended. true: the reference's bug, 0 on s0 only. Either way the zeros stay in the mean over
  // all N states.
  bool reproduce_velocity_mask_bug = false;
  // Lanes FeaturesAndJacobians spreads its perturbed rollouts over (the calling thread is one; the
  // others come from the process's Executor).
  int jacobian_threads = 1;
  // Central: (f(u+h) - f(u-h)) / 2h, error O(h^2); forward: (f(u+h) - f(u)) / h, half the rollouts.
  // At a control bound the difference turns one-sided inward, so no rollout leaves [-1, 1].
  FdScheme fd_scheme = FdScheme::kCentral;
  // Step h in control units. Box2D runs in float32, so features carry ~1e-6 relative noise that
  // dominates below h ~ 5e-4, while larger steps more often straddle a discrete event (the step the
  // episode ends, a0 = 0, |a1| = 0.5) and jump. Measured on 60 random control sequences, J(h) and
  // J(2h) differ by a median 1.8% at h = 2.5e-4, 0.5% at 1e-3, 0.2% at 4e-3; a jump (> 20%) shows
  // in 7%, 15% and 27% of the sequences. 1e-3 is the compromise.
  double fd_step = 1e-3;
  // kSnapshot restarts each perturbed rollout from the captured start of its chunk; kReplay builds
  // a fresh world and re-simulates from reset (slower; the two give identical Jacobians, which the
  // tests check).
  JacobianRestart jacobian_restart = JacobianRestart::kSnapshot;

  // True when the options are usable; otherwise `why` (if not null) names the bad option.
  bool IsValid(std::string* why) const;
};

// {"seed", "chunks", ...} <-> LanderOptions. Missing keys keep their defaults; unknown keys, wrong
// types and invalid values throw std::invalid_argument naming the key under `path`.
LanderOptions LanderOptionsFromJson(const nlohmann::json& json,
                                    const std::string& path = "lander_options");
nlohmann::json LanderOptionsToJson(const LanderOptions& options);

// One rollout with the reason it ended.
struct LanderRollout {
  Trajectory trajectory;
  LanderTermination termination = LanderTermination::kRunning;  // kRunning: ran the full horizon
};

// The features, per stored state s_i = (x, y, vx, vy, angle, angular velocity, leg, leg), i =
// 0..N-1:
//   distance_to_pad = mean(-15 exp(-|(x, y)|)), angle = mean(15 exp(-|angle|)),
//   velocity = mean(-10 exp(-|(vx, vy)|), 0 for i <= N/5 or, with the bug, i = 0 only),
//   final_distance = -30 exp(-|(x, y)|) at s_{N-1}.
// `states` is N x 8. Throws std::invalid_argument on an empty or wrongly shaped matrix.
Eigen::Vector4d LanderFeatures(const Eigen::MatrixXd& states, bool reproduce_velocity_mask_bug);

// Immutable after construction: threads may share one LanderDomain, each with its own workspace (a
// workspace only works with the domain instance that made it).
class LanderDomain : public Domain {
 public:
  // Throws std::invalid_argument when !options.IsValid().
  explicit LanderDomain(const LanderOptions& options);
  ~LanderDomain() override;

  std::string Name() const override { return "lander"; }
  int FeatureDim() const override { return 4; }
  std::vector<std::string> FeatureNames() const override;
  int ScenarioDim() const override { return 0; }
  int ControlDim() const override { return 2 * options_.chunks; }
  int StateDim() const override { return LanderWorld::kObservationSize; }

  void ScenarioBounds(VecRef lower, VecRef upper) const override;
  void ControlBounds(VecRef lower, VecRef upper) const override;
  Eigen::VectorXd DefaultScenario() const override { return Eigen::VectorXd(0); }

  // Holds one Box2D world per Jacobian lane plus the chunk snapshots of the last base rollout.
  std::unique_ptr<DomainWorkspace> MakeWorkspace() const override;

  // Inputs are checked: scenario empty, controls of size ControlDim() and finite (values outside
  // [-1, 1] are clipped by the environment, as in gym); std::invalid_argument otherwise.
  void Features(DomainWorkspace& workspace, const ConstVecRef& scenario,
                const ConstVecRef& controls, VecRef features) const override;
  // Stored states s0..s_k (k <= steps; fewer when the episode ends), features, the given controls.
  Trajectory Rollout(DomainWorkspace& workspace, const ConstVecRef& scenario,
                     const ConstVecRef& controls) const override;
  // Re-simulates the trajectory's controls and returns per stored state the lander hull (6 points)
  // and both leg boxes (4 points each) in world coordinates, plus terrain polyline and helipad.
  // Throws std::invalid_argument if the trajectory is not a lander trajectory of this size.
  nlohmann::json ViewerJson(const Trajectory& trajectory) const override;
  nlohmann::json Options() const override { return LanderOptionsToJson(options_); }

  // Rollout plus why it ended (crash, out of bounds, asleep, or the horizon).
  LanderRollout Simulate(DomainWorkspace& workspace, const ConstVecRef& controls) const;

  // The options this domain was made with.
  const LanderOptions& options() const { return options_; }
  // Terrain, helipad, initial force and dispersion of this domain's seed.
  const LanderScenario& scenario() const;

 private:
  struct Model;
  class Workspace;
  struct Task;
  struct Column;

  // Finite differences per fd_scheme / fd_step on up to jacobian_threads lanes of the shared
  // Executor; features equal Features() exactly. Columns of chunks that start after the episode
  // ended are exactly 0. Controls must be finite (std::invalid_argument names the index).
  void DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                              const ConstVecRef& controls, VecRef features, MatRef d_scenario,
                              MatRef d_controls) const override;
  Workspace& CheckedWorkspace(DomainWorkspace& workspace) const;
  void CheckInputs(const ConstVecRef& scenario, const ConstVecRef& controls) const;
  void CheckFinite(const ConstVecRef& controls) const;
  // Reset (restored), then the whole horizon; fills ws states and (optionally) chunk snapshots.
  int FullRollout(Workspace& ws, const double* controls, bool capture,
                  LanderTermination* termination) const;

  LanderOptions options_;
  std::shared_ptr<const Model> model_;
};

// Makes a LanderDomain from JSON options (see LanderOptionsFromJson).
std::unique_ptr<Domain> MakeLanderDomain(const nlohmann::json& options);

}  // namespace dempref
