#pragma once
// Fetch Reach (reference facts §4): a Fetch arm moved through a mocap weld towards a goal pad on a
// table, past an obstacle box, on MuJoCo 2.2 with the project's own arm model
// (fetch_simulator.hpp).
//
// Controls: `chunks` piecewise-constant 7-vectors (Δposition 3, Δquaternion 4), each held for
// steps / chunks control steps and clipped to [-1, 1]. States: the start state then one per step
// (steps + 1 rows, as the reference's stored demo has 151), each the 7 arm joint angles and the
// grip site position p. Features, averaged over the rows:
//   goal = -25 exp(-|p - goal|), table = -5 exp(-|p_z - table_z|), obstacle = 40 (1 - exp(-|p -
//   box|)),
// with the scene's goal centre, table centre height (0.1, not the top) and obstacle centre.
// Jacobians are finite differences; each perturbed rollout restarts from a snapshot of the MuJoCo
// state at the start of the chunk it perturbs (bit-identical to a rollout from the start), and the
// perturbations are spread over `jacobian_threads` lanes of the process's Executor, each with its
// own mjData.

#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "domains/domain.hpp"
#include "domains/fetch/fetch_simulator.hpp"

namespace dempref {

// Options of a FetchDomain; JSON keys are the member names.
struct FetchOptions {
  enum class FdScheme { kForward, kCentral };

  // "train" (FetchReach-v1 with DemPref's obstacles) or "test" (FetchReachTest-v1: obstacle and
  // goal moved, start shoulder_pan negated).
  std::string scene = "train";
  // Piecewise-constant control chunks (the reference's query_length: 5).
  int chunks = 5;
  // Control steps of 10 ms after reset (the reference's time_steps: 150); a multiple of chunks.
  int steps = 150;
  // MJCF file to load instead of the embedded model; it must use the embedded model's names (see
  // domains/fetch/model/fetch_reach.xml). The scene option still places the boxes.
  std::string model_path;
  // Lanes FeaturesAndJacobians spreads its perturbed rollouts over (the calling thread is one; the
  // others come from the process's Executor).
  int jacobian_threads = 1;
  // Start height of the torso lift joint, metres, within [0, 0.3861]. The facts give 0.38; the
  // reference's stored demo starts 0.38 m lower, as if the torso had been left at 0.
  double torso_lift = 0.38;
  // Forward: (f(u+h) - f(u)) / h; central: (f(u+h) - f(u-h)) / 2h, about twice the rollouts. At a
  // control bound the difference turns one-sided inward, so no rollout leaves [-1, 1].
  FdScheme fd_scheme = FdScheme::kForward;
  // Step h in control units. Contact and joint-limit events lie closer together than 1e-5 in
  // control space, so larger steps measure jumps rather than slopes. Measured on 12 random 150-step
  // control sequences in [-1, 1]: J(1e-7) and J(1e-6) differ by a median 0.06% (7 of 12 within
  // 20%), J(1e-6) and J(1e-5) by a median 100% (none within 20%); amplitude 0.3: 0.016% and 33%.
  double fd_step = 1e-6;

  // True when the options are usable; otherwise `why` (if not null) names the bad option.
  bool IsValid(std::string* why) const;
};

// {"scene", "chunks", ...} <-> FetchOptions. Missing keys keep their defaults; unknown keys, wrong
// types and invalid values throw std::invalid_argument naming the key under `path`.
FetchOptions FetchOptionsFromJson(const nlohmann::json& json,
                                  const std::string& path = "fetch_options");
nlohmann::json FetchOptionsToJson(const FetchOptions& options);

// The three features of one grip position in a scene (goal, table, obstacle).
Eigen::Vector3d FetchStateFeatures(const Eigen::Vector3d& grip, const FetchScene& scene);

class FetchDomain : public Domain {
 public:
  static constexpr int kFeatureDim = 3;

  // Loads the model (embedded or options.model_path). Throws std::invalid_argument for bad options
  // or a model that does not load or lacks the required names.
  explicit FetchDomain(const FetchOptions& options);
  ~FetchDomain() override;

  std::string Name() const override { return "fetch"; }
  int FeatureDim() const override { return kFeatureDim; }
  std::vector<std::string> FeatureNames() const override;
  int ScenarioDim() const override { return 0; }
  int ControlDim() const override { return FetchSimulator::kActionDim * options_.chunks; }
  int StateDim() const override { return FetchSimulator::kStateDim; }

  void ScenarioBounds(VecRef lower, VecRef upper) const override;
  // [-1, 1] for every control (gym clips the action to its Box(-1, 1, (7,)).
  void ControlBounds(VecRef lower, VecRef upper) const override;
  Eigen::VectorXd DefaultScenario() const override { return Eigen::VectorXd(0); }

  // Owns jacobian_threads mjData, one per lane (the first also serves plain rollouts), and the
  // chunk snapshots.
  std::unique_ptr<DomainWorkspace> MakeWorkspace() const override;

  // Controls must be finite (std::invalid_argument names the index otherwise); values beyond
  // [-1, 1] are clipped. A simulation that goes unstable throws std::runtime_error.
  void Features(DomainWorkspace& workspace, const ConstVecRef& scenario,
                const ConstVecRef& controls, VecRef features) const override;
  Trajectory Rollout(DomainWorkspace& workspace, const ConstVecRef& scenario,
                     const ConstVecRef& controls) const override;
  // {"domain", "scene", "dt", "gripper_path": [[x, y, z] per state], "arm_joints": [[7 angles] per
  //  state], "joint_names", "boxes": [{"name", "center", "half_size"} for table, obstacle, goal]}.
  // Throws std::invalid_argument if the trajectory's states are not N x 10.
  nlohmann::json ViewerJson(const Trajectory& trajectory) const override;
  nlohmann::json Options() const override { return FetchOptionsToJson(options_); }

  const FetchOptions& options() const { return options_; }
  const FetchSimulator& simulator() const { return *simulator_; }
  int StepsPerChunk() const { return options_.steps / options_.chunks; }

 private:
  class Workspace;

  // Forward (or central) differences per fd_step on up to jacobian_threads lanes of the shared
  // Executor, each perturbed rollout restarted from its chunk's snapshot.
  void DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                              const ConstVecRef& controls, VecRef features, MatRef d_scenario,
                              MatRef d_controls) const override;
  Workspace& CheckedWorkspace(DomainWorkspace& workspace) const;
  void CheckInputs(const ConstVecRef& scenario, const ConstVecRef& controls) const;
  void CheckFinite(const ConstVecRef& controls) const;
  // Reset, then every step; fills ws.states and ws.row_features, and the chunk snapshots if asked.
  void BaseRollout(Workspace& ws, const ConstVecRef& controls, bool snapshots) const;
  // Restores chunk `chunk`'s snapshot into `data` and runs to the end with `controls` (already
  // clipped); returns the sum of the features of rows chunk * StepsPerChunk() + 1 .. steps.
  Eigen::Vector3d SuffixFeatureSum(Workspace& ws, mjData* data, const double* controls,
                                   int chunk) const;

  FetchOptions options_;
  std::unique_ptr<const FetchSimulator> simulator_;
};

// Makes a FetchDomain from JSON options (see FetchOptionsFromJson).
std::unique_ptr<Domain> MakeFetchDomain(const nlohmann::json& options);

}  // namespace dempref
