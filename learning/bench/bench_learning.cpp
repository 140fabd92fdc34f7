// Timings of the learning library's hot paths on realistic sizes: one query-objective evaluation
// (with and without gradient) over 50,000 posterior samples, and one full posterior sampling run.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <random>

#include "learning/posterior.hpp"
#include "learning/query_objective.hpp"
#include "learning/sampler.hpp"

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
// number of options, with gradient (0/1).
void BM_QueryObjective(benchmark::State& state) {
  const auto kind =
      state.range(0) == 0 ? ObjectiveKind::kVolumeRemoval : ObjectiveKind::kInformationGain;
  const AnswerModel model = state.range(1) == 0   ? AnswerModel::kPickBest
                            : state.range(1) == 1 ? AnswerModel::kRanking
                                                  : AnswerModel::kApproxPair;
  const int n = static_cast<int>(state.range(2));
  const bool with_gradient = state.range(3) != 0;
  static const Eigen::MatrixXd samples = RandomSamples(kSamples, kFeatures, 7);
  const dempref::QueryObjective objective(kind, model, 5.0, n, &samples);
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
                 "/n=" + std::to_string(n) + (with_gradient ? "/grad" : "/value"));
}
BENCHMARK(BM_QueryObjective)
    ->ArgNames({"kind", "model", "n", "grad"})
    ->Args({0, 1, 3, 1})
    ->Args({0, 1, 3, 0})
    ->Args({1, 1, 3, 1})
    ->Args({1, 1, 3, 0})
    ->Args({0, 0, 3, 1})
    ->Args({1, 0, 3, 1})
    ->Args({0, 2, 2, 1})
    ->Args({0, 1, 2, 1})
    ->Args({0, 1, 4, 1})
    ->Args({1, 1, 5, 1})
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
