// Driver rollout and feature-Jacobian cost (query horizon: 10 steps; demonstration: 50 steps).

#include <benchmark/benchmark.h>

#include <random>

#include "domains/driver/driver_domain.hpp"

namespace dempref {
namespace {

DriverOptions Horizon(int steps) {
  DriverOptions o;
  o.steps = steps;
  o.store_initial_state = steps != 50;
  return o;
}

Eigen::VectorXd RandomControls(const Domain& domain) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::VectorXd c(domain.ControlDim());
  for (auto& v : c) v = u(rng);
  return c;
}

void BM_DriverRollout(benchmark::State& state) {
  const DriverDomain domain(Horizon(static_cast<int>(state.range(0))));
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd c = RandomControls(domain), s = domain.DefaultScenario();
  Eigen::VectorXd phi(4);
  for (auto _ : state) {
    domain.Features(*ws, s, c, phi);
    benchmark::DoNotOptimize(phi.data());
  }
}
BENCHMARK(BM_DriverRollout)->Arg(10)->Arg(50)->Unit(benchmark::kMicrosecond);

void BM_DriverJacobian(benchmark::State& state) {
  const DriverDomain domain(Horizon(static_cast<int>(state.range(0))));
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd c = RandomControls(domain), s = domain.DefaultScenario();
  Eigen::VectorXd phi(4);
  Eigen::MatrixXd js(4, domain.ScenarioDim()), jc(4, domain.ControlDim());
  for (auto _ : state) {
    domain.FeaturesAndJacobians(*ws, s, c, phi, js, jc);
    benchmark::DoNotOptimize(jc.data());
  }
}
BENCHMARK(BM_DriverJacobian)->Arg(10)->Arg(50)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace dempref

BENCHMARK_MAIN();
