#pragma once
// The interface every domain implements: an immutable model (constants, bounds, features) plus a
// per-thread workspace it creates (MuJoCo's mjModel/mjData split). The sampler, objectives,
// optimisers and sessions see domains only through this interface.

#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace dempref {

using VecRef = Eigen::Ref<Eigen::VectorXd>;
using ConstVecRef = Eigen::Ref<const Eigen::VectorXd>;
using MatRef = Eigen::Ref<Eigen::MatrixXd>;
using ConstMatRef = Eigen::Ref<const Eigen::MatrixXd>;

// Scratch memory for the rollouts of one thread. Created by Domain::MakeWorkspace(), never shared
// between threads; thread safety comes from one workspace per thread, never from locks.
class DomainWorkspace {
 public:
  virtual ~DomainWorkspace() = default;
};

// One rollout, as stored, exported and shown to a person.
struct Trajectory {
  std::string domain;        // Domain::Name() of the domain that made it
  Eigen::VectorXd scenario;  // scenario variables used (size Domain::ScenarioDim(), may be empty)
  Eigen::VectorXd controls;  // decision variables (size Domain::ControlDim())
  Eigen::MatrixXd states;    // one row per stored state (Domain::StateDim() columns)
  Eigen::VectorXd features;  // Φ(ξ) (size Domain::FeatureDim())
};

class Domain {
 public:
  virtual ~Domain() = default;

  // Short lower-case name: "driver", "lander", "fetch".
  virtual std::string Name() const = 0;
  virtual int FeatureDim() const = 0;
  virtual std::vector<std::string> FeatureNames() const = 0;
  // Continuous scenario variables shared by all options of one query and optimised with them
  // (Driver: both cars' initial states and the other car's controls). Zero where the scenario is
  // fixed.
  virtual int ScenarioDim() const = 0;
  // Decision variables of one trajectory (piecewise-constant chunks flattened chunk-major).
  virtual int ControlDim() const = 0;
  virtual int StateDim() const = 0;

  // Box bounds; the vectors must already have the right sizes.
  virtual void ScenarioBounds(VecRef lower, VecRef upper) const = 0;
  virtual void ControlBounds(VecRef lower, VecRef upper) const = 0;
  // The scenario a demonstration or a fixed-scenario query uses.
  virtual Eigen::VectorXd DefaultScenario() const = 0;

  virtual std::unique_ptr<DomainWorkspace> MakeWorkspace() const = 0;

  // Φ(ξ) for the rollout of (scenario, controls).
  virtual void Features(DomainWorkspace& workspace, const ConstVecRef& scenario,
                        const ConstVecRef& controls, VecRef features) const = 0;

  // Φ and its Jacobians: d_scenario is FeatureDim x ScenarioDim, d_controls FeatureDim x
  // ControlDim. Every size is checked here, once for all domains (std::invalid_argument naming the
  // argument, its size and the size wanted), before the domain's DoFeaturesAndJacobians runs.
  void FeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                            const ConstVecRef& controls, VecRef features, MatRef d_scenario,
                            MatRef d_controls) const;

  // The whole rollout (states and features), for storage and display.
  virtual Trajectory Rollout(DomainWorkspace& workspace, const ConstVecRef& scenario,
                             const ConstVecRef& controls) const = 0;

  // What a viewer needs to draw the trajectory (domain-specific geometry per step).
  virtual nlohmann::json ViewerJson(const Trajectory& trajectory) const = 0;

  // The options this domain instance was made with (round-trips through MakeDomain).
  virtual nlohmann::json Options() const = 0;

  // Options of the domain instance demonstrations use (Driver: 50 steps instead of 10; the others
  // use the query horizon, so this is Options()).
  virtual nlohmann::json DemonstrationOptions() const { return Options(); }

  // The query-horizon trajectory that stands for a demonstration as the first Iterated-Correction
  // incumbent. Default: the demonstration re-simulated in this domain (same scenario and controls).
  virtual Trajectory IncumbentFromDemonstration(DomainWorkspace& workspace,
                                                const Trajectory& demonstration) const {
    return Rollout(workspace, demonstration.scenario, demonstration.controls);
  }

 private:
  // FeaturesAndJacobians once the sizes are right: what a domain implements. Values (finiteness,
  // the workspace's owner) are still the domain's to check.
  virtual void DoFeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                                      const ConstVecRef& controls, VecRef features,
                                      MatRef d_scenario, MatRef d_controls) const = 0;
};

// Makes a domain by name ("driver", "lander", "fetch") with JSON options (may be empty, see each
// domain's options struct). Throws std::invalid_argument naming the bad name or option.
std::unique_ptr<Domain> MakeDomain(const std::string& name, const nlohmann::json& options = {});

// Names MakeDomain accepts.
std::vector<std::string> DomainNames();

// Throws std::invalid_argument for a name MakeDomain does not know, listing the known ones.
void CheckDomainName(const std::string& name);
// A domain name read from JSON at `path`: a string MakeDomain knows, else std::invalid_argument
// ("session.domain: unknown domain "nope" (known: driver, lander, fetch)").
std::string ReadDomainName(const nlohmann::json& value, const std::string& path);

// Reads `options` as domain `name`'s options without building the domain (no model is loaded);
// throws std::invalid_argument naming an unknown name, or the bad key under `path`
// ("session.domain_options.steps must be ...").
void CheckDomainOptions(const std::string& name, const nlohmann::json& options,
                        const std::string& path);

// The true weight each domain's simulated experiments use (reference facts §2-4), normalised.
// Throws std::invalid_argument for a name MakeDomain does not know, listing the known ones.
Eigen::VectorXd DefaultTrueWeight(const std::string& domain);

}  // namespace dempref
