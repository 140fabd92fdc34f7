#include "learning/sampler.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/FFT>

namespace dempref {
namespace {

// Our own draws from the raw 64-bit engine: the std distributions' outputs are
// implementation-defined, these are the same everywhere mt19937_64 is.
class Draws {
 public:
  explicit Draws(std::uint64_t seed) : engine_(seed) {}

  // Uniform on [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

  // Standard normal by Marsaglia's polar method (no trigonometry; the second value is cached).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * Uniform() - 1.0;
      v = 2.0 * Uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double factor = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * factor;
    has_spare_ = true;
    return u * factor;
  }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// Sums of the tallied states, shifted by the first one so that the covariance does not suffer from
// cancellation when the chain sits far from the origin.
struct RunningMoments {
  explicit RunningMoments(int dim)
      : shift(Eigen::VectorXd::Zero(dim)),
        sum(Eigen::VectorXd::Zero(dim)),
        sum_outer(Eigen::MatrixXd::Zero(dim, dim)),
        centred(dim) {}

  void Add(const Eigen::VectorXd& x) {
    if (count == 0) shift = x;
    centred = x - shift;
    sum += centred;
    const int d = static_cast<int>(x.size());
    for (int j = 0; j < d; ++j) {
      for (int i = j; i < d; ++i) sum_outer(i, j) += centred[i] * centred[j];
    }
    ++count;
  }

  // Sample covariance (lower triangle filled, then mirrored) of the tallied states.
  void Covariance(Eigen::MatrixXd* cov) const {
    const double n = static_cast<double>(count);
    *cov = sum_outer;
    const int d = static_cast<int>(sum.size());
    for (int j = 0; j < d; ++j) {
      for (int i = j; i < d; ++i) {
        (*cov)(i, j) = (sum_outer(i, j) - sum[i] * sum[j] / n) / (n - 1.0);
        (*cov)(j, i) = (*cov)(i, j);
      }
    }
  }

  Eigen::VectorXd shift, sum;
  Eigen::MatrixXd sum_outer;
  Eigen::VectorXd centred;
  long count = 0;
};

// Runs the chain; fills the kept states into `chain` (dim x num_samples, one column per sample).
void RunAdaptiveMetropolis(const PosteriorModel& model, const SamplerOptions& options,
                           Eigen::MatrixXd* chain, SamplerSummary* summary) {
  const auto start = std::chrono::steady_clock::now();
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("SamplePosterior: " + why);
  if (!model.IsValid(&why)) throw std::invalid_argument("SamplePosterior: " + why);
  const CompiledPosterior density(model);
  const int d = model.dim;
  const long total = static_cast<long>(options.burn_in) + options.num_samples;

  Draws draws(options.seed);
  Eigen::VectorXd scratch;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(d);
  Eigen::VectorXd proposal(d);
  Eigen::VectorXd z(d);
  double log_p = density.LogDensity(x, &scratch);
  // Proposal factor: x' = x + L z with L L^T the proposal covariance.
  Eigen::MatrixXd factor = std::sqrt(options.initial_variance) * Eigen::MatrixXd::Identity(d, d);
  Eigen::MatrixXd cov(d, d);
  Eigen::LLT<Eigen::MatrixXd> llt(d);
  const double scaling = 2.4 * 2.4 / d;
  RunningMoments moments(d);

  chain->resize(d, options.num_samples);
  long accepted = 0;
  int updates = 0;
  for (long t = 1; t <= total; ++t) {
    if (options.poll && t % options.poll_interval == 0) options.poll();
    for (int i = 0; i < d; ++i) z[i] = draws.Normal();
    for (int i = 0; i < d; ++i) {
      double step = 0.0;
      for (int j = 0; j <= i; ++j) step += factor(i, j) * z[j];
      proposal[i] = x[i] + step;
    }
    // The uniform is drawn every iteration so the stream does not depend on where proposals land.
    const double log_u = std::log(1.0 - draws.Uniform());
    bool accept = false;
    if (proposal.squaredNorm() < 1.0) {
      const double log_p_new = density.LogDensity(proposal, &scratch);
      if (log_u < log_p_new - log_p) {
        accept = true;
        x.swap(proposal);
        log_p = log_p_new;
        ++accepted;
      }
    }
    // As PyMC2's greedy AdaptiveMetropolis: before the delay only accepted states feed adaptation.
    if (accept || t > options.adapt_delay) moments.Add(x);
    if (t >= options.adapt_delay && (t - options.adapt_delay) % options.adapt_interval == 0 &&
        moments.count >= 2) {
      moments.Covariance(&cov);
      cov *= scaling;
      cov.diagonal().array() += scaling * options.adapt_epsilon;
      llt.compute(cov);
      if (llt.info() == Eigen::Success) {
        factor = llt.matrixL();
        ++updates;
      }
    }
    if (t > options.burn_in) chain->col(t - options.burn_in - 1) = x;
  }

  if (summary != nullptr) {
    summary->iterations = static_cast<int>(total);
    summary->acceptance_rate = total > 0 ? static_cast<double>(accepted) / total : 0.0;
    summary->covariance_updates = updates;
    summary->effective_sample_size = 0.0;
    if (options.compute_effective_sample_size) {
      double ess = std::numeric_limits<double>::infinity();
      Eigen::VectorXd series(options.num_samples);
      for (int i = 0; i < d; ++i) {
        series = chain->row(i).transpose();
        ess = std::min(ess, EffectiveSampleSize(series));
      }
      summary->effective_sample_size = ess;
    }
    summary->seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
}

// γ_t = (1/N) Σ_i x_i x_{i+t} for every lag t, by zero-padded FFT (no circular wrap-around).
Eigen::VectorXd AutocovarianceByFft(const Eigen::VectorXd& centred) {
  const Eigen::Index n = centred.size();
  Eigen::Index padded = 1;
  while (padded < 2 * n) padded *= 2;
  Eigen::VectorXd signal = Eigen::VectorXd::Zero(padded);
  signal.head(n) = centred;
  Eigen::FFT<double> fft;
  Eigen::VectorXcd spectrum;
  fft.fwd(spectrum, signal);
  spectrum = spectrum.cwiseAbs2().cast<std::complex<double>>();
  Eigen::VectorXd correlation;
  fft.inv(correlation, spectrum);
  return correlation.head(n) / static_cast<double>(n);
}

}  // namespace

bool SamplerOptions::IsValid(std::string* why) const {
  auto fail = [why](const std::string& text) {
    if (why != nullptr) *why = "sampler options: " + text;
    return false;
  };
  if (num_samples < 1) return fail("num_samples must be >= 1, got " + std::to_string(num_samples));
  if (burn_in < 0) return fail("burn_in must be >= 0, got " + std::to_string(burn_in));
  if (!std::isfinite(initial_variance) || initial_variance <= 0.0) {
    return fail("initial_variance must be finite and > 0, got " + std::to_string(initial_variance));
  }
  if (adapt_delay < 0) return fail("adapt_delay must be >= 0, got " + std::to_string(adapt_delay));
  if (adapt_interval < 1) {
    return fail("adapt_interval must be >= 1, got " + std::to_string(adapt_interval));
  }
  if (!std::isfinite(adapt_epsilon) || adapt_epsilon < 0.0) {
    return fail("adapt_epsilon must be finite and >= 0, got " + std::to_string(adapt_epsilon));
  }
  if (poll_interval < 1) {
    return fail("poll_interval must be >= 1, got " + std::to_string(poll_interval));
  }
  return true;
}

Eigen::MatrixXd SamplePosteriorChain(const PosteriorModel& model, const SamplerOptions& options,
                                     SamplerSummary* summary) {
  Eigen::MatrixXd chain;
  RunAdaptiveMetropolis(model, options, &chain, summary);
  return chain.transpose();
}

Eigen::MatrixXd SamplePosterior(const PosteriorModel& model, const SamplerOptions& options,
                                SamplerSummary* summary) {
  Eigen::MatrixXd chain;
  RunAdaptiveMetropolis(model, options, &chain, summary);
  // A state still at the origin (nothing accepted yet) has no direction; it stays zero.
  for (Eigen::Index s = 0; s < chain.cols(); ++s) {
    const double norm = chain.col(s).norm();
    if (norm > 0.0) chain.col(s) /= norm;
  }
  return chain.transpose();
}

double EffectiveSampleSize(const Eigen::Ref<const Eigen::VectorXd>& chain) {
  const Eigen::Index n = chain.size();
  if (n < 4) return static_cast<double>(n);
  if (!chain.allFinite())
    throw std::invalid_argument("EffectiveSampleSize: non-finite value in chain");
  // A constant chain (never moved) carries no information about its spread.
  if (chain.maxCoeff() == chain.minCoeff()) return 0.0;
  const Eigen::VectorXd centred = chain.array() - chain.mean();
  // Lags one by one (O(N) each) while few are needed; a slowly mixing chain needs many, and then
  // all of them at once by FFT (O(N log N)) keeps the cost bounded.
  constexpr Eigen::Index kDirectLags = 256;
  Eigen::VectorXd all_lags;
  auto autocovariance = [&](Eigen::Index lag) {
    if (lag < kDirectLags) {
      return centred.head(n - lag).dot(centred.tail(n - lag)) / static_cast<double>(n);
    }
    if (all_lags.size() == 0) all_lags = AutocovarianceByFft(centred);
    return all_lags[lag];
  };
  const double gamma0 = autocovariance(0);
  if (!(gamma0 > 0.0)) return 0.0;
  // Geyer (1992): pair sums Γ_m = γ_{2m} + γ_{2m+1} while positive, forced non-increasing.
  double sum_pairs = 0.0;
  double previous = std::numeric_limits<double>::infinity();
  for (Eigen::Index m = 0; 2 * m + 1 < n; ++m) {
    const double even = m == 0 ? gamma0 : autocovariance(2 * m);
    double pair = even + autocovariance(2 * m + 1);
    if (!(pair > 0.0)) break;
    pair = std::min(pair, previous);
    sum_pairs += pair;
    previous = pair;
  }
  const double variance = -gamma0 + 2.0 * sum_pairs;
  if (!(variance > 0.0)) return static_cast<double>(n);
  return static_cast<double>(n) * gamma0 / variance;
}

}  // namespace dempref
