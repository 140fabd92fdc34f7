#include "learning/sampler.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace dempref {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Each comparison allows this many Monte Carlo standard errors, sd / sqrt(ESS of that very
// statistic): with ~20 comparisons a correct sampler fails one with probability ~1e-4.
constexpr double kSigmas = 4.5;

// A posterior with a demonstration and ranked queries, so that it is neither flat nor a point.
PosteriorModel TestModel(int dim, int num_queries, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  PosteriorModel model(dim);
  model.beta_demo = 0.5;
  model.beta_pref = 5.0;
  Eigen::VectorXd demo(dim);
  for (int j = 0; j < dim; ++j) demo[j] = 2.0 * uniform(rng);
  model.AddDemonstration(demo);
  Eigen::VectorXd w_true(dim);
  for (int j = 0; j < dim; ++j) w_true[j] = uniform(rng);
  for (int q = 0; q < num_queries; ++q) {
    Eigen::MatrixXd options(3, dim);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < dim; ++j) options(i, j) = uniform(rng);
    }
    const Eigen::Vector3d r = options * w_true;
    Answer ranking = {0, 1, 2};
    std::sort(ranking.begin(), ranking.end(), [&](int a, int b) { return r[a] > r[b]; });
    model.AddAnswer({options, ranking, AnswerModel::kRanking});
  }
  return model;
}

// Posterior expectations of statistics f_k(w) by the midpoint rule on a polar (2-D) or spherical
// (3-D) grid over the unit ball; also returns E[f_k²] for the standard deviations.
struct GridMoments {
  std::vector<double> mean, mean_square;
};
GridMoments IntegrateOnGrid(
    const PosteriorModel& model,
    const std::vector<std::function<double(const Eigen::VectorXd&)>>& stats) {
  const CompiledPosterior density(model);
  Eigen::VectorXd scratch;
  const size_t k = stats.size();
  std::vector<double> sum(k, 0.0), sum_square(k, 0.0);
  double total = 0.0;
  // log densities are shifted by their value at 0 to stay in range (the shape is all that counts).
  const double shift = density.LogDensity(Eigen::VectorXd::Zero(model.dim), &scratch);
  auto add = [&](const Eigen::VectorXd& w, double volume) {
    const double weight = std::exp(density.LogDensity(w, &scratch) - shift) * volume;
    total += weight;
    for (size_t s = 0; s < k; ++s) {
      const double value = stats[s](w);
      sum[s] += weight * value;
      sum_square[s] += weight * value * value;
    }
  };
  if (model.dim == 2) {
    const int nr = 400, nt = 720;
    for (int i = 0; i < nr; ++i) {
      const double r = (i + 0.5) / nr;
      for (int j = 0; j < nt; ++j) {
        const double t = 2.0 * kPi * (j + 0.5) / nt;
        add(Eigen::Vector2d(r * std::cos(t), r * std::sin(t)), r);
      }
    }
  } else {
    const int nr = 80, np = 90, na = 180;
    for (int i = 0; i < nr; ++i) {
      const double r = (i + 0.5) / nr;
      for (int j = 0; j < np; ++j) {
        const double polar = kPi * (j + 0.5) / np;
        for (int l = 0; l < na; ++l) {
          const double azimuth = 2.0 * kPi * (l + 0.5) / na;
          add(Eigen::Vector3d(r * std::sin(polar) * std::cos(azimuth),
                              r * std::sin(polar) * std::sin(azimuth), r * std::cos(polar)),
              r * r * std::sin(polar));
        }
      }
    }
  }
  GridMoments moments;
  for (size_t s = 0; s < k; ++s) {
    moments.mean.push_back(sum[s] / total);
    moments.mean_square.push_back(sum_square[s] / total);
  }
  return moments;
}

// Checks the chain's average of every statistic against the grid, within kSigmas standard errors.
void ExpectChainMatchesGrid(const PosteriorModel& model, const Eigen::MatrixXd& chain,
                            const std::vector<std::function<double(const Eigen::VectorXd&)>>& stats,
                            const std::vector<std::string>& names) {
  const GridMoments grid = IntegrateOnGrid(model, stats);
  for (size_t s = 0; s < stats.size(); ++s) {
    Eigen::VectorXd series(chain.rows());
    for (Eigen::Index t = 0; t < chain.rows(); ++t) series[t] = stats[s](chain.row(t).transpose());
    const double ess = EffectiveSampleSize(series);
    ASSERT_GT(ess, 500.0) << names[s];
    const double sd = std::sqrt(std::max(0.0, grid.mean_square[s] - grid.mean[s] * grid.mean[s]));
    EXPECT_NEAR(series.mean(), grid.mean[s], kSigmas * sd / std::sqrt(ess))
        << names[s] << ": sd " << sd << ", ess " << ess;
  }
}

// Angles (in [0, 2π), measured from `cut`) that split the 2-D posterior's direction into `bins`
// parts of equal mass, from the marginal of the angle on a fine polar grid (interpolated in cells).
std::vector<double> AngleQuantiles(const PosteriorModel& model, double cut, int bins) {
  const CompiledPosterior density(model);
  Eigen::VectorXd scratch;
  const int nr = 400, nt = 1440;
  const double cell = 2.0 * kPi / nt;
  const double shift = density.LogDensity(Eigen::Vector2d::Zero(), &scratch);
  std::vector<double> mass(nt, 0.0);
  double total = 0.0;
  for (int j = 0; j < nt; ++j) {
    const double t = cut + (j + 0.5) * cell;
    for (int i = 0; i < nr; ++i) {
      const double r = (i + 0.5) / nr;
      mass[j] +=
          std::exp(density.LogDensity(Eigen::Vector2d(r * std::cos(t), r * std::sin(t)), &scratch) -
                   shift) *
          r;
    }
    total += mass[j];
  }
  std::vector<double> edges;
  double cumulative = 0.0;
  int j = 0;
  for (int k = 1; k < bins; ++k) {
    const double target = total * k / bins;
    while (cumulative + mass[j] < target) cumulative += mass[j++];
    edges.push_back((j + (target - cumulative) / mass[j]) * cell);
  }
  return edges;
}

TEST(SamplerTest, MatchesIntegratedPosteriorIn2D) {
  const PosteriorModel model = TestModel(2, 3, 21);
  SamplerOptions options;
  options.seed = 3;
  SamplerSummary summary;
  const Eigen::MatrixXd chain = SamplePosteriorChain(model, options, &summary);
  ASSERT_EQ(chain.rows(), 50000);
  EXPECT_EQ(summary.iterations, 51000);
  EXPECT_GT(summary.acceptance_rate, 0.1);
  EXPECT_LT(summary.acceptance_rate, 0.9);
  EXPECT_GT(summary.covariance_updates, 200);
  EXPECT_GT(summary.effective_sample_size, 1000.0);
  EXPECT_LT(chain.rowwise().squaredNorm().maxCoeff(), 1.0);

  const Eigen::Vector2d fixed = Eigen::Vector2d(0.3, -1.0).normalized();
  const std::vector<std::function<double(const Eigen::VectorXd&)>> stats = {
      [](const Eigen::VectorXd& w) { return w[0]; }, [](const Eigen::VectorXd& w) { return w[1]; },
      [](const Eigen::VectorXd& w) { return w.norm(); },
      [&](const Eigen::VectorXd& w) { return w.dot(fixed) / w.norm(); }};
  const std::vector<std::string> names = {"w0", "w1", "|w|", "cos(w, v)"};
  ExpectChainMatchesGrid(model, chain, stats, names);

  // Histogram of the direction: 6 bins of equal posterior mass, cut opposite the chain's mean so
  // that the mass sits mid-range; each should hold 1/6 of the samples.
  const Eigen::RowVector2d mean = chain.colwise().mean();
  const double cut = std::atan2(-mean[1], -mean[0]);
  const std::vector<double> edges = AngleQuantiles(model, cut, 6);
  for (int bin = 0; bin < 6; ++bin) {
    Eigen::VectorXd inside(chain.rows());
    for (Eigen::Index t = 0; t < chain.rows(); ++t) {
      const double angle =
          std::fmod(std::atan2(chain(t, 1), chain(t, 0)) - cut + 4.0 * kPi, 2.0 * kPi);
      const int index =
          static_cast<int>(std::upper_bound(edges.begin(), edges.end(), angle) - edges.begin());
      inside[t] = index == bin ? 1.0 : 0.0;
    }
    const double ess = EffectiveSampleSize(inside);
    ASSERT_GT(ess, 500.0) << "bin " << bin;
    EXPECT_NEAR(inside.mean(), 1.0 / 6.0, kSigmas * std::sqrt(5.0 / 36.0 / ess))
        << "bin " << bin << ", ess " << ess;
  }
}

TEST(SamplerTest, MatchesIntegratedPosteriorIn3D) {
  const PosteriorModel model = TestModel(3, 2, 33);
  SamplerOptions options;
  options.seed = 4;
  options.num_samples = 40000;
  SamplerSummary summary;
  const Eigen::MatrixXd chain = SamplePosteriorChain(model, options, &summary);
  EXPECT_GT(summary.effective_sample_size, 1000.0);
  const Eigen::Vector3d fixed = Eigen::Vector3d(1.0, 0.5, -0.5).normalized();
  const std::vector<std::function<double(const Eigen::VectorXd&)>> stats = {
      [](const Eigen::VectorXd& w) { return w[0]; }, [](const Eigen::VectorXd& w) { return w[1]; },
      [](const Eigen::VectorXd& w) { return w[2]; },
      [](const Eigen::VectorXd& w) { return w.squaredNorm(); },
      [&](const Eigen::VectorXd& w) { return w.dot(fixed) / w.norm(); }};
  ExpectChainMatchesGrid(model, chain, stats, {"w0", "w1", "w2", "|w|^2", "cos(w, v)"});
}

TEST(SamplerTest, WithoutDataFillsTheBallUniformly) {
  // Uniform on the 4-D unit ball: E[w_j] = 0, E|w|² = d/(d+2), E|w|⁴ = d/(d+4).
  const int d = 4;
  SamplerOptions options;
  options.seed = 8;
  const Eigen::MatrixXd chain = SamplePosteriorChain(PosteriorModel(d), options);
  const Eigen::VectorXd norm2 = chain.rowwise().squaredNorm();
  const double mean2 = d / (d + 2.0);
  const double sd2 = std::sqrt(d / (d + 4.0) - mean2 * mean2);
  EXPECT_NEAR(norm2.mean(), mean2, kSigmas * sd2 / std::sqrt(EffectiveSampleSize(norm2)));
  for (int j = 0; j < d; ++j) {
    const Eigen::VectorXd coordinate = chain.col(j);
    EXPECT_NEAR(coordinate.mean(), 0.0,
                kSigmas * std::sqrt(1.0 / (d + 2.0) / EffectiveSampleSize(coordinate)));
  }
}

TEST(SamplerTest, SameSeedSameSamplesOtherSeedOther) {
  const PosteriorModel model = TestModel(4, 5, 7);
  SamplerOptions options;
  options.num_samples = 3000;
  options.seed = 11;
  const Eigen::MatrixXd a = SamplePosterior(model, options);
  const Eigen::MatrixXd b = SamplePosterior(model, options);
  EXPECT_TRUE(a == b);
  options.seed = 12;
  const Eigen::MatrixXd c = SamplePosterior(model, options);
  EXPECT_FALSE(a == c);
  EXPECT_GT((a - c).cwiseAbs().maxCoeff(), 0.1);
}

TEST(SamplerTest, SamplesAreTheNormalisedChain) {
  const PosteriorModel model = TestModel(3, 4, 9);
  SamplerOptions options;
  options.num_samples = 2000;
  options.seed = 5;
  const Eigen::MatrixXd samples = SamplePosterior(model, options);
  const Eigen::MatrixXd chain = SamplePosteriorChain(model, options);
  ASSERT_EQ(samples.rows(), 2000);
  ASSERT_EQ(samples.cols(), 3);
  for (Eigen::Index s = 0; s < samples.rows(); ++s) {
    EXPECT_NEAR(samples.row(s).norm(), 1.0, 1e-12);
    EXPECT_LT((samples.row(s) - chain.row(s).normalized()).norm(), 1e-12);
  }
}

TEST(SamplerTest, PollIsCalledEveryIntervalAndCanStopTheRun) {
  const PosteriorModel model = TestModel(3, 4, 9);
  SamplerOptions options;
  options.num_samples = 2000;
  options.burn_in = 500;
  options.seed = 5;
  const Eigen::MatrixXd unpolled = SamplePosterior(model, options);
  std::vector<long> calls;
  long iteration = 0;
  options.poll_interval = 100;
  options.poll = [&] { calls.push_back(iteration += 100); };
  // Polling does not change the draw.
  EXPECT_TRUE(SamplePosterior(model, options) == unpolled);
  ASSERT_EQ(calls.size(), 25u);  // (500 + 2000) / 100
  EXPECT_EQ(calls.back(), 2500);
  // A poll that throws ends the run at once: no further poll, the exception comes out.
  struct Stop {};
  int polls = 0;
  options.poll = [&] {
    if (++polls == 3) throw Stop{};
  };
  EXPECT_THROW(SamplePosterior(model, options), Stop);
  EXPECT_EQ(polls, 3);
}

TEST(SamplerTest, RejectsBadOptionsAndModels) {
  const PosteriorModel model = TestModel(2, 1, 1);
  std::string why;
  SamplerOptions options;
  EXPECT_TRUE(options.IsValid(&why));
  options.num_samples = 0;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("num_samples"), std::string::npos);
  EXPECT_THROW(SamplePosterior(model, options), std::invalid_argument);
  options = SamplerOptions();
  options.initial_variance = -1.0;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("initial_variance"), std::string::npos);
  options = SamplerOptions();
  options.adapt_interval = 0;
  EXPECT_FALSE(options.IsValid(&why));
  options = SamplerOptions();
  options.poll_interval = 0;
  EXPECT_FALSE(options.IsValid(&why));
  EXPECT_NE(why.find("poll_interval"), std::string::npos);
  EXPECT_THROW(SamplePosterior(PosteriorModel(0), SamplerOptions()), std::invalid_argument);
}

Eigen::VectorXd Ar1(double rho, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::VectorXd x(n);
  x[0] = normal(rng);
  for (int t = 1; t < n; ++t) x[t] = rho * x[t - 1] + std::sqrt(1.0 - rho * rho) * normal(rng);
  return x;
}

TEST(SamplerTest, EffectiveSampleSizeOfKnownChains) {
  const int n = 100000;
  // AR(1) with coefficient ρ: ESS = N (1 − ρ) / (1 + ρ).
  for (double rho : {0.0, 0.5, 0.9}) {
    const double expected = n * (1.0 - rho) / (1.0 + rho);
    EXPECT_NEAR(EffectiveSampleSize(Ar1(rho, n, 17)), expected, 0.1 * expected) << "rho " << rho;
  }
  EXPECT_EQ(EffectiveSampleSize(Eigen::VectorXd::Constant(100, 0.3)), 0.0);
}

TEST(SamplerTest, EffectiveSampleSizeOfSlowChainsMatchesDirectGeyer) {
  // ρ = 0.995 needs lags far beyond the ones computed one by one (the FFT path); compare it with
  // Geyer's estimator written out with every autocovariance summed directly.
  const Eigen::VectorXd x = Ar1(0.995, 20000, 19);
  const Eigen::Index n = x.size();
  const Eigen::VectorXd c = x.array() - x.mean();
  auto gamma = [&](Eigen::Index t) {
    double sum = 0.0;
    for (Eigen::Index i = 0; i + t < n; ++i) sum += c[i] * c[i + t];
    return sum / n;
  };
  double sum_pairs = 0.0, previous = INFINITY;
  for (Eigen::Index m = 0; 2 * m + 1 < n; ++m) {
    double pair = gamma(2 * m) + gamma(2 * m + 1);
    if (!(pair > 0.0)) break;
    pair = std::min(pair, previous);
    sum_pairs += pair;
    previous = pair;
  }
  const double expected = n * gamma(0) / (-gamma(0) + 2.0 * sum_pairs);
  ASSERT_LT(expected, 500.0);  // i.e. hundreds of lags were needed
  EXPECT_NEAR(EffectiveSampleSize(x), expected, 1e-8 * expected);
}

}  // namespace
}  // namespace dempref
