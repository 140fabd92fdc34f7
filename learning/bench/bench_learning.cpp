// Timings of the learning library's hot paths on realistic sizes: one query-objective evaluation
// (with and without gradient) over 50,000 posterior samples, and one full posterior sampling run.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "learning/posterior.hpp"
#include "learning/query_objective.hpp"
#include "learning/sampler.hpp"
#include "learning/vector_math.hpp"

namespace {

using dempref::AnswerModel;
using dempref::ObjectiveKind;

constexpr int kFeatures = 4;
constexpr int kSamples = 50000;

// Unit-length directions, deterministic.
Eigen::MatrixXd RandomSamples(int count, int dim, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd samples(count, dim);
  for (int s = 0; s < count; ++s) {
    for (int j = 0; j < dim; ++j) samples(s, j) = normal(rng);
    samples.row(s).normalize();
  }
  return samples;
}

Eigen::MatrixXd RandomOptions(int n, int dim, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd options(n, dim);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < dim; ++j) options(i, j) = uniform(rng);
  }
  return options;
}

// Args: kind (0 volume removal, 1 information gain), model (0 pick best, 1 ranking, 2 approx pair),
// number of options, with gradient (0/1), kernels (0 baseline SSE2, 1 AVX2, 2 AVX-512; the widest
// the CPU has of those asked for: 2 is what Evaluate picks by default), tree kernel (0 the general
// one, 1 the one compiled for the shape where there is one: what Evaluate picks by default).
void BM_QueryObjective(benchmark::State& state) {
  const auto kind =
      state.range(0) == 0 ? ObjectiveKind::kVolumeRemoval : ObjectiveKind::kInformationGain;
  const AnswerModel model = state.range(1) == 0   ? AnswerModel::kPickBest
                            : state.range(1) == 1 ? AnswerModel::kRanking
                                                  : AnswerModel::kApproxPair;
  const int n = static_cast<int>(state.range(2));
  const bool with_gradient = state.range(3) != 0;
  static const Eigen::MatrixXd samples = RandomSamples(kSamples, kFeatures, 7);
  dempref::QueryObjective objective(kind, model, 5.0, n, &samples);
  using Kernels = dempref::QueryObjective::Kernels;
  if (state.range(4) == 0) objective.set_kernels(Kernels::kBaseline);
  if (state.range(4) == 1 && objective.kernels() == Kernels::kAvx512)
    objective.set_kernels(Kernels::kAvx2);
  if (state.range(5) == 0) objective.set_general_tree_kernel();
  const bool compiled_tree =
      objective.tree_kernel() != dempref::QueryObjective::TreeKernel::kGeneral;
  const Eigen::MatrixXd options = RandomOptions(n, kFeatures, 11);
  dempref::ObjectiveWorkspace workspace;
  Eigen::MatrixXd gradient;
  for (auto _ : state) {
    const double value =
        objective.Evaluate(options, workspace, with_gradient ? &gradient : nullptr);
    benchmark::DoNotOptimize(value);
    benchmark::ClobberMemory();
  }
  state.SetLabel(dempref::ToString(kind) + "/" + dempref::ToString(model) +
                 "/n=" + std::to_string(n) + (with_gradient ? "/grad" : "/value") +
                 (objective.kernels() == Kernels::kAvx512 ? "/avx512"
                  : objective.kernels() == Kernels::kAvx2 ? "/avx2"
                                                          : "/sse2") +
                 (compiled_tree ? "/compiled-tree" : ""));
}
BENCHMARK(BM_QueryObjective)
    ->ArgNames({"kind", "model", "n", "grad", "isa", "tree"})
    ->Args({0, 1, 3, 1, 2, 1})
    ->Args({0, 1, 3, 0, 2, 1})
    ->Args({1, 1, 3, 1, 2, 1})
    ->Args({1, 1, 3, 0, 2, 1})
    ->Args({0, 0, 3, 1, 2, 1})
    ->Args({1, 0, 3, 1, 2, 1})
    ->Args({0, 2, 2, 1, 2, 1})
    ->Args({0, 1, 2, 1, 2, 1})
    ->Args({0, 1, 4, 1, 2, 1})
    ->Args({0, 1, 5, 1, 2, 1})
    ->Args({0, 1, 5, 0, 2, 1})
    ->Args({1, 1, 5, 1, 2, 1})
    ->Args({1, 1, 5, 0, 2, 1})
    ->Args({1, 1, 3, 1, 0, 1})
    ->Args({1, 1, 3, 0, 0, 1})
    ->Args({1, 1, 5, 1, 0, 1})
    ->Args({1, 1, 5, 0, 0, 1})
    ->Args({1, 1, 3, 1, 2, 0})
    ->Args({1, 1, 3, 0, 2, 0})
    ->Args({0, 1, 3, 1, 2, 0})
    ->Args({1, 1, 3, 1, 0, 0})
    ->Args({1, 0, 3, 1, 2, 0})
    ->Args({1, 1, 3, 1, 1, 1})
    ->Args({1, 1, 3, 0, 1, 1})
    ->Args({1, 1, 5, 1, 1, 1})
    ->Args({1, 1, 5, 0, 1, 1})
    ->Unit(benchmark::kMicrosecond);

// The floor the objective is measured against: information gain of a 3-option ranking query
// written out for exactly that shape, one loop per pass over blocks of samples, with the same
// SIMD exp/log (vector_math) and no answer tables. The same samples and options as
// BM_QueryObjective; the setup checks that both give the same value and gradient. Everything is
// inlined into FusedBaseline and FusedAvx2, so that the latter is compiled for AVX2 throughout.
class FusedRanking3 {
 public:
  static constexpr int kBlock = 256;
  static constexpr int kLanes = 8;

  // Value of I(answer; w) (β = `beta`); the gradient d/dΦ (3 x F) when `gradient` is not null.
  template <bool kGradient>
  [[gnu::always_inline]] static double Evaluate(const Eigen::MatrixXd& samples,
                                                const Eigen::MatrixXd& options, double beta,
                                                Eigen::MatrixXd* gradient) {
    // Sums per lane (a vectorised reduction without -ffast-math); the sample count must be a
    // multiple of kLanes.
    Block b;
    double mean_lanes[6][kLanes] = {}, entropy_lanes[kLanes] = {};
    const Eigen::Index count = samples.rows();
    for (Eigen::Index begin = 0; begin < count; begin += kBlock) {
      const int rows = static_cast<int>(std::min<Eigen::Index>(kBlock, count - begin));
      b.Prepare(samples, options, beta, begin, rows);
      for (int l0 = 0; l0 < rows; l0 += kLanes) {
        for (int k = 0; k < kLanes; ++k) {
          double p[6], log_p[6];
          b.Answers(l0 + k, p, log_p);
          for (int a = 0; a < 6; ++a) {
            mean_lanes[a][k] += p[a];
            entropy_lanes[k] += p[a] * log_p[a];
          }
        }
      }
    }
    double mean[6] = {}, sum_p_log_p = 0.0;
    for (int k = 0; k < kLanes; ++k) {
      for (int a = 0; a < 6; ++a) mean[a] += mean_lanes[a][k];
      sum_p_log_p += entropy_lanes[k];
    }
    double entropy = 0.0, log_mean[6];
    for (int a = 0; a < 6; ++a) {
      mean[a] /= static_cast<double>(count);
      log_mean[a] = mean[a] > 0.0 ? std::log(mean[a]) : 0.0;
      entropy -= mean[a] * log_mean[a];
    }
    const double value = entropy + sum_p_log_p / static_cast<double>(count);
    if (!kGradient) return value;
    const Eigen::Index dim = samples.cols();
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(3, dim);
    double d[3][kBlock];
    for (Eigen::Index begin = 0; begin < count; begin += kBlock) {
      const int rows = static_cast<int>(std::min<Eigen::Index>(kBlock, count - begin));
      b.Prepare(samples, options, beta, begin, rows);
      for (int l = 0; l < rows; ++l) {
        double p[6], log_p[6], c[6];
        b.Answers(l, p, log_p);
        for (int a = 0; a < 6; ++a) c[a] = p[a] * (log_p[a] - log_mean[a]);
        // Answers 0..5 are 012 021 102 120 201 210; the first choice is from {0,1,2}, the second
        // from the two left. ∂P/∂r_i = P (Σ_k [i = item_k] − [i ∈ subset_k] e_i / Σ_subset e).
        const double first0 = c[0] + c[1], first1 = c[2] + c[3], first2 = c[4] + c[5];
        const double all = first0 + first1 + first2;
        const double e1 = b.e1[l], e2 = b.e2[l];
        const double through_all = all * b.inv_all[l];
        // Second choices: from {1,2} (answers 0, 1), {0,2} (2, 3), {0,1} (4, 5).
        const double s12 = first0 * b.inv_12[l], s02 = first1 * b.inv_02[l],
                     s01 = first2 * b.inv_01[l];
        d[0][l] = first0 + c[2] + c[4] - (through_all + s02 + s01);
        d[1][l] = first1 + c[0] + c[5] - e1 * (through_all + s12 + s01);
        d[2][l] = first2 + c[1] + c[3] - e2 * (through_all + s12 + s02);
      }
      for (Eigen::Index j = 0; j < dim; ++j) {
        const double* w = samples.col(j).data() + begin;
        for (int i = 0; i < 3; ++i) {
          double dot[kLanes] = {};
          for (int l0 = 0; l0 < rows; l0 += kLanes) {
            for (int k = 0; k < kLanes; ++k) dot[k] += d[i][l0 + k] * w[l0 + k];
          }
          for (int k = 0; k < kLanes; ++k) sum(i, j) += dot[k];
        }
      }
    }
    *gradient = sum * (beta / static_cast<double>(count));
    return value;
  }

 private:
  // One block's per-sample terms, relative to option 0: e_i = exp(r_i − r_0).
  struct Block {
    double d1[kBlock], d2[kBlock], e1[kBlock], e2[kBlock];
    double inv_all[kBlock], inv_12[kBlock], inv_02[kBlock], inv_01[kBlock];
    double log_all[kBlock], log_12[kBlock], log_02[kBlock], log_01[kBlock];

    [[gnu::always_inline]] void Prepare(const Eigen::MatrixXd& samples,
                                        const Eigen::MatrixXd& options, double beta,
                                        Eigen::Index begin, int rows) {
      const Eigen::Index dim = samples.cols();
      for (int l = 0; l < rows; ++l) d1[l] = d2[l] = 0.0;
      for (Eigen::Index j = 0; j < dim; ++j) {
        const double* w = samples.col(j).data() + begin;
        const double a1 = beta * (options(1, j) - options(0, j));
        const double a2 = beta * (options(2, j) - options(0, j));
        for (int l = 0; l < rows; ++l) {
          d1[l] += a1 * w[l];
          d2[l] += a2 * w[l];
        }
      }
      for (int l = 0; l < rows; ++l) {
        e1[l] = d1[l];
        e2[l] = d2[l];
      }
      dempref::vector_math::ExpInPlace(e1, rows);
      dempref::vector_math::ExpInPlace(e2, rows);
      for (int l = 0; l < rows; ++l) {
        log_all[l] = 1.0 + e1[l] + e2[l];
        log_12[l] = e1[l] + e2[l];
        log_02[l] = 1.0 + e2[l];
        log_01[l] = 1.0 + e1[l];
        inv_all[l] = 1.0 / log_all[l];
        inv_12[l] = 1.0 / log_12[l];
        inv_02[l] = 1.0 / log_02[l];
        inv_01[l] = 1.0 / log_01[l];
      }
      dempref::vector_math::LogInPlace(log_all, rows);
      dempref::vector_math::LogInPlace(log_12, rows);
      dempref::vector_math::LogInPlace(log_02, rows);
      dempref::vector_math::LogInPlace(log_01, rows);
    }

    // P and log P of the six rankings for sample l.
    [[gnu::always_inline]] void Answers(int l, double* p, double* log_p) const {
      const double first0 = inv_all[l], first1 = e1[l] * inv_all[l], first2 = e2[l] * inv_all[l];
      p[0] = first0 * e1[l] * inv_12[l];
      p[1] = first0 * e2[l] * inv_12[l];
      p[2] = first1 * inv_02[l];
      p[3] = first1 * e2[l] * inv_02[l];
      p[4] = first2 * inv_01[l];
      p[5] = first2 * e1[l] * inv_01[l];
      log_p[0] = -log_all[l] + d1[l] - log_12[l];
      log_p[1] = -log_all[l] + d2[l] - log_12[l];
      log_p[2] = d1[l] - log_all[l] - log_02[l];
      log_p[3] = d1[l] - log_all[l] + d2[l] - log_02[l];
      log_p[4] = d2[l] - log_all[l] - log_01[l];
      log_p[5] = d2[l] - log_all[l] + d1[l] - log_01[l];
    }
  };
};

double FusedBaseline(const Eigen::MatrixXd& samples, const Eigen::MatrixXd& options, bool grad,
                     Eigen::MatrixXd* gradient) {
  return grad ? FusedRanking3::Evaluate<true>(samples, options, 5.0, gradient)
              : FusedRanking3::Evaluate<false>(samples, options, 5.0, nullptr);
}
#if defined(__x86_64__)
[[gnu::target("avx2")]] double FusedAvx2(const Eigen::MatrixXd& samples,
                                         const Eigen::MatrixXd& options, bool grad,
                                         Eigen::MatrixXd* gradient) {
  return grad ? FusedRanking3::Evaluate<true>(samples, options, 5.0, gradient)
              : FusedRanking3::Evaluate<false>(samples, options, 5.0, nullptr);
}
#if defined(__clang__)
#define BENCH_AVX512 gnu::target("avx512f")
#else
#define BENCH_AVX512 gnu::target("avx512f,prefer-vector-width=512")
#endif
[[BENCH_AVX512]] double FusedAvx512(const Eigen::MatrixXd& samples, const Eigen::MatrixXd& options,
                                    bool grad, Eigen::MatrixXd* gradient) {
  return grad ? FusedRanking3::Evaluate<true>(samples, options, 5.0, gradient)
              : FusedRanking3::Evaluate<false>(samples, options, 5.0, nullptr);
}
#endif

// Args: with gradient (0/1), instruction set (0 SSE2, 1 AVX2, 2 AVX-512, as BM_QueryObjective's
// kernels: the widest the CPU has of those asked for).
void BM_FusedInformationGainRanking3(benchmark::State& state) {
  static const Eigen::MatrixXd samples = RandomSamples(kSamples, kFeatures, 7);
  const Eigen::MatrixXd options = RandomOptions(3, kFeatures, 11);
  const bool grad = state.range(0) != 0;
  const bool avx2 = state.range(1) >= 1 && dempref::QueryObjective::Avx2Available();
  const bool avx512 = state.range(1) >= 2 && dempref::QueryObjective::Avx512Available();
  auto run = [&](Eigen::MatrixXd* gradient) {
#if defined(__x86_64__)
    if (avx512) return FusedAvx512(samples, options, grad, gradient);
    if (avx2) return FusedAvx2(samples, options, grad, gradient);
#endif
    return FusedBaseline(samples, options, grad, gradient);
  };
  // Same value and gradient as the real objective, or the comparison means nothing.
  const dempref::QueryObjective objective(ObjectiveKind::kInformationGain, AnswerModel::kRanking,
                                          5.0, 3, &samples);
  dempref::ObjectiveWorkspace workspace;
  Eigen::MatrixXd expected_gradient, gradient;
  const double expected = objective.Evaluate(options, workspace, &expected_gradient);
  const double fused = grad ? run(&gradient) : run(nullptr);
  if (std::abs(fused - expected) > 1e-12 ||
      (grad && (gradient - expected_gradient).cwiseAbs().maxCoeff() > 1e-12)) {
    state.SkipWithError("the fused loop disagrees with QueryObjective");
    return;
  }
  for (auto _ : state) {
    const double value = grad ? run(&gradient) : run(nullptr);
    benchmark::DoNotOptimize(value);
    benchmark::ClobberMemory();
  }
  state.SetLabel(std::string("fused information_gain/ranking/n=3") + (grad ? "/grad" : "/value") +
                 (avx512 ? "/avx512"
                  : avx2 ? "/avx2"
                         : "/sse2"));
}
BENCHMARK(BM_FusedInformationGainRanking3)
    ->ArgNames({"grad", "isa"})
    ->Args({1, 2})
    ->Args({0, 2})
    ->Args({1, 1})
    ->Args({0, 1})
    ->Args({1, 0})
    ->Args({0, 0})
    ->Unit(benchmark::kMicrosecond);

// The posterior of 25 ranked queries of 3 options plus a demonstration, d = 4, default options
// (51,000 iterations). Arg: compute the ESS (0/1).
void BM_SamplePosterior(benchmark::State& state) {
  dempref::PosteriorModel model(kFeatures);
  model.AddDemonstration(Eigen::Vector4d(1.0, -0.5, 0.3, 2.0));
  const Eigen::Vector4d w_true = Eigen::Vector4d(0.5, -0.3, 0.6, -0.5).normalized();
  for (int q = 0; q < 25; ++q) {
    const Eigen::MatrixXd options = RandomOptions(3, kFeatures, 100 + q);
    const Eigen::Vector3d rewards = options * w_true;
    dempref::Answer ranking = {0, 1, 2};
    std::sort(ranking.begin(), ranking.end(),
              [&](int a, int b) { return rewards[a] > rewards[b]; });
    model.AddAnswer({options, ranking, AnswerModel::kRanking});
  }
  dempref::SamplerOptions options;
  options.compute_effective_sample_size = state.range(0) != 0;
  dempref::SamplerSummary summary;
  for (auto _ : state) {
    const Eigen::MatrixXd samples = dempref::SamplePosterior(model, options, &summary);
    benchmark::DoNotOptimize(samples.data());
  }
  state.counters["acceptance"] = summary.acceptance_rate;
  state.counters["ess"] = summary.effective_sample_size;
}
BENCHMARK(BM_SamplePosterior)->ArgName("ess")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_CompiledLogDensity(benchmark::State& state) {
  dempref::PosteriorModel model(kFeatures);
  for (int q = 0; q < 25; ++q)
    model.AddAnswer({RandomOptions(3, kFeatures, 200 + q), {2, 0, 1}, AnswerModel::kRanking});
  const dempref::CompiledPosterior compiled(model);
  Eigen::VectorXd scratch;
  const Eigen::Vector4d w(0.1, -0.2, 0.3, 0.4);
  for (auto _ : state) benchmark::DoNotOptimize(compiled.LogDensity(w, &scratch));
}
BENCHMARK(BM_CompiledLogDensity);

}  // namespace

BENCHMARK_MAIN();
