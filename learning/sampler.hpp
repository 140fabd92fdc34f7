#pragma once
// Posterior samples by adaptive Metropolis on the unit ball (Haario et al. 2001, as the reference's
// PyMC2 sampler): start at 0, Gaussian proposal with covariance I·initial_variance, re-estimated at
// iterations adapt_delay, adapt_delay + adapt_interval, ... as (2.4²/d)(C + ε I), C the covariance
// of the states tallied so far (before adapt_delay only accepted states are tallied: PyMC2's
// "greedy" rule; afterwards every state). Proposals outside the open ball are rejected.
// Deterministic per seed: mt19937_64 with our own uniform and polar-method normal draws.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>

#include "learning/posterior.hpp"

namespace dempref {

struct SamplerOptions {
  int num_samples = 50000;  // samples kept after burn-in (no thinning)
  int burn_in = 1000;       // iterations discarded first
  double initial_variance = 1.0 / 5000.0;
  int adapt_delay = 1000;       // iterations before the first covariance update
  int adapt_interval = 200;     // iterations between covariance updates
  double adapt_epsilon = 1e-5;  // added to the covariance diagonal to keep it positive definite
  std::uint64_t seed = 0;
  // The ESS costs O(N · lags) per dimension (a few ms for 50,000 samples); off leaves it at 0.
  bool compute_effective_sample_size = true;
  // Called every poll_interval iterations (empty: never). Whatever it throws ends the run there:
  // the coordinator's speculation stops a moot branch's update this way, as a new answer comes.
  std::function<void()> poll;
  int poll_interval = 1024;
  bool IsValid(std::string* why) const;
};

struct SamplerSummary {
  int iterations = 0;
  double acceptance_rate = 0.0;        // accepted proposals / iterations
  double effective_sample_size = 0.0;  // min over dimensions, of the unnormalised chain
  double seconds = 0.0;
  int covariance_updates = 0;  // proposal re-estimations that succeeded (Cholesky ok)
};

// Returns num_samples x dim, each row normalised to unit length (the reference normalises before
// use; a state still at the origin, i.e. nothing accepted yet, stays zero). Throws
// std::invalid_argument if the options or the model are invalid.
Eigen::MatrixXd SamplePosterior(const PosteriorModel& model, const SamplerOptions& options,
                                SamplerSummary* summary = nullptr);

// The same run, but the raw chain (num_samples x dim, inside the open unit ball, not normalised):
// what the posterior's moments are checked against, and what the ESS is computed on. Same seed and
// options give exactly the rows SamplePosterior normalises.
Eigen::MatrixXd SamplePosteriorChain(const PosteriorModel& model, const SamplerOptions& options,
                                     SamplerSummary* summary = nullptr);

// Effective sample size of one scalar chain (Geyer's initial monotone sequence estimator): N γ_0 /
// (−γ_0 + 2 Σ Γ_m), Γ_m = γ_{2m} + γ_{2m+1} summed while positive and forced non-increasing.
// 0 for a constant chain; N for chains shorter than 4.
double EffectiveSampleSize(const Eigen::Ref<const Eigen::VectorXd>& chain);

}  // namespace dempref
