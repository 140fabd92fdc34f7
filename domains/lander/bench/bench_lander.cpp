// Lander rollout and feature-Jacobian timings (microseconds), for sizing optimiser budgets.
// Two control sequences: "free_fall" (zero controls, crashes after 58 steps, 59 states) and
// "full_horizon" (a gentle main engine and side corrections keep it flying all 150 steps, the worst
// case).

#include <benchmark/benchmark.h>

#include <string>

#include "domains/lander/lander_domain.hpp"

namespace {

using dempref::LanderDomain;
using dempref::LanderOptions;

Eigen::VectorXd Controls(const std::string& kind) {
  Eigen::VectorXd u = Eigen::VectorXd::Zero(20);
  if (kind == "full_horizon") {
    u << 0.22, -0.67, 0.18, -0.24, 0.17, -0.56, 0.18, 0.70, 0.16, -0.37, 0.14, 0.41, -0.01, 0.95,
        0.06, 0.91, 0.01, -0.71, 0.20, 0.55;
  }
  return u;
}

void BM_Rollout(benchmark::State& state, const std::string& kind) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd u = Controls(kind);
  Eigen::VectorXd phi(4);
  for (auto _ : state) {
    domain.Features(*ws, Eigen::VectorXd(0), u, phi);
    benchmark::DoNotOptimize(phi.data());
  }
  state.counters["states"] =
      static_cast<double>(domain.Rollout(*ws, Eigen::VectorXd(0), u).states.rows());
}

void BM_Jacobian(benchmark::State& state, const std::string& kind, int threads,
                 const char* restart) {
  LanderOptions options;
  options.jacobian_threads = threads;
  options.jacobian_restart = std::string(restart) == "replay"
                                 ? LanderOptions::JacobianRestart::kReplay
                                 : LanderOptions::JacobianRestart::kSnapshot;
  const LanderDomain domain{options};
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd u = Controls(kind);
  Eigen::VectorXd phi(4);
  Eigen::MatrixXd d_scenario(4, 0);
  Eigen::MatrixXd d_controls(4, domain.ControlDim());
  for (auto _ : state) {
    domain.FeaturesAndJacobians(*ws, Eigen::VectorXd(0), u, phi, d_scenario, d_controls);
    benchmark::DoNotOptimize(d_controls.data());
  }
  state.counters["states"] =
      static_cast<double>(domain.Rollout(*ws, Eigen::VectorXd(0), u).states.rows());
}

BENCHMARK_CAPTURE(BM_Rollout, free_fall, std::string("free_fall"))->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Rollout, full_horizon, std::string("full_horizon"))
    ->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Jacobian, free_fall_1thread, std::string("free_fall"), 1, "snapshot")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Jacobian, free_fall_2threads, std::string("free_fall"), 2, "snapshot")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Jacobian, full_horizon_1thread, std::string("full_horizon"), 1, "snapshot")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Jacobian, full_horizon_2threads, std::string("full_horizon"), 2, "snapshot")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_Jacobian, full_horizon_1thread_replay, std::string("full_horizon"), 1,
                  "replay")
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
