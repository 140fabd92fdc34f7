// Fetch Reach timings: one rollout (Features), one feature Jacobian, and the project's primitive
// arm model against gym's original mesh model on the same mocap rollout. The mesh model is read
// from
// ../shared/reference/gym-fetch-assets when present (DEMPREF_SHARED_DIR, or the first argument
// --gym_assets=DIR); its comparison is skipped otherwise.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "domains/fetch/collision_prefilter.hpp"
#include "domains/fetch/fetch_domain.hpp"
#include "domains/fetch/gym_fetch_model.hpp"

namespace dempref {
namespace {

std::string g_gym_assets = std::string(DEMPREF_SHARED_DIR) + "/reference/gym-fetch-assets";

Eigen::VectorXd RandomControls(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) x[i] = u(rng);
  return x;
}

// Argument "prefilter" 0 times MuJoCo's narrow phase without the early-outs, for the ratio.
void BM_FetchRollout(benchmark::State& state) {
  FetchDomain domain(FetchOptions{});
  SetCollisionPrefiltersEnabled(state.range(0) != 0);
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd controls = RandomControls(domain.ControlDim(), 1);
  Eigen::VectorXd phi(3);
  for (auto _ : state) {
    domain.Features(*ws, Eigen::VectorXd(0), controls, phi);
    benchmark::DoNotOptimize(phi.data());
  }
  state.counters["physics_steps"] = domain.options().steps * FetchSimulator::kSubsteps;
  SetCollisionPrefiltersEnabled(true);
}
BENCHMARK(BM_FetchRollout)->ArgName("prefilter")->Arg(1)->Arg(0)->Unit(benchmark::kMicrosecond);

void BM_FetchJacobian(benchmark::State& state) {
  FetchOptions options;
  options.jacobian_threads = static_cast<int>(state.range(0));
  options.fd_scheme =
      state.range(1) ? FetchOptions::FdScheme::kCentral : FetchOptions::FdScheme::kForward;
  FetchDomain domain(options);
  SetCollisionPrefiltersEnabled(state.range(2) != 0);
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd controls = RandomControls(domain.ControlDim(), 2);
  Eigen::VectorXd phi(3);
  Eigen::MatrixXd ds(3, 0), dc(3, domain.ControlDim());
  for (auto _ : state) {
    domain.FeaturesAndJacobians(*ws, Eigen::VectorXd(0), controls, phi, ds, dc);
    benchmark::DoNotOptimize(dc.data());
  }
  SetCollisionPrefiltersEnabled(true);
}
BENCHMARK(BM_FetchJacobian)
    ->ArgNames({"threads", "central", "prefilter"})
    ->Args({1, 0, 1})
    ->Args({1, 0, 0})
    ->Args({2, 0, 1})
    ->Args({1, 1, 1})
    ->Unit(benchmark::kMicrosecond);

// The same mocap rollout for any Fetch model, whatever its joint names: both models pay exactly the
// same control logic, so the ratio measures the model (geometry, contacts, degrees of freedom).
class MocapRollout {
 public:
  MocapRollout(const mjModel* m, const std::string& prefix, bool gym) : m_(m), gym_(gym) {
    const auto joint_adr = [&](const std::string& name) {
      const int j = mj_name2id(m, mjOBJ_JOINT, (prefix + name).c_str());
      if (j < 0) throw std::runtime_error("no joint " + prefix + name);
      return m->jnt_qposadr[j];
    };
    for (const char* name : FetchSimulator::ArmJointNames()) arm_.push_back(joint_adr(name));
    torso_ = joint_adr("torso_lift_joint");
    if (gym) {
      for (int i = 0; i < 3; ++i) slides_.push_back(joint_adr("slide" + std::to_string(i)));
      fingers_ = {joint_adr("l_gripper_finger_joint"), joint_adr("r_gripper_finger_joint")};
    }
    gripper_ = mj_name2id(m, mjOBJ_BODY, (prefix + "gripper_link").c_str());
    mocap_ = m->body_mocapid[mj_name2id(m, mjOBJ_BODY, (prefix + "mocap").c_str())];
  }

  void Run(mjData* d, const Eigen::VectorXd& controls, int steps, int chunks) const {
    const FetchScene scene = FetchTrainScene();
    mj_resetData(m_, d);
    for (size_t i = 0; i < slides_.size(); ++i) d->qpos[slides_[i]] = kGymBaseSlides[i];
    d->qpos[torso_] = 0.38;
    for (int i = 0; i < 7; ++i) d->qpos[arm_[i]] = scene.arm_start[i];
    mj_kinematics(m_, d);
    mju_copy3(d->mocap_pos + 3 * mocap_, d->xpos + 3 * gripper_);
    mju_copy4(d->mocap_quat + 4 * mocap_, d->xquat + 4 * gripper_);
    mj_forward(m_, d);
    for (int step = 0; step < steps; ++step) {
      const double* a = controls.data() + 7 * (step / (steps / chunks));
      for (int k = 0; k < 3; ++k)
        d->mocap_pos[3 * mocap_ + k] = d->xpos[3 * gripper_ + k] + 0.05 * a[k];
      double q[4];
      for (int k = 0; k < 4; ++k) q[k] = d->xquat[4 * gripper_ + k] + a[3 + k];
      mju_normalize4(q);
      mju_copy4(d->mocap_quat + 4 * mocap_, q);
      for (int s = 0; s < FetchSimulator::kSubsteps; ++s) mj_step(m_, d);
      for (int f : fingers_) d->qpos[f] = 0.0;  // gym's FetchReach blocks the fingers every step
      mj_kinematics(m_, d);
    }
  }

 private:
  const mjModel* m_;
  bool gym_;
  std::vector<int> arm_, slides_, fingers_;
  int torso_ = -1, gripper_ = -1, mocap_ = -1;
};

struct ComparedModel {
  MjModelPtr model;
  std::string prefix;
  bool gym = false;
};

ComparedModel MakeComparedModel(bool gym) {
  const FetchScene scene = FetchTrainScene();
  if (gym) return {LoadGymFetchModel(g_gym_assets, &scene), "robot0:", true};
  return {
      LoadMjcfFromMemory({{"fetch_reach.xml", std::string(EmbeddedFetchModelXml())}}, "embedded"),
      "", false};
}

void BM_ModelRollout(benchmark::State& state) {
  const bool gym = state.range(0) != 0;
  if (gym && !GymFetchAssetsPresent(g_gym_assets)) {
    state.SkipWithError(("gym assets not found in " + g_gym_assets).c_str());
    return;
  }
  const ComparedModel cm = MakeComparedModel(gym);
  const MocapRollout rollout(cm.model.get(), cm.prefix, cm.gym);
  MjDataPtr d = MakeMjData(*cm.model);
  const Eigen::VectorXd controls = RandomControls(35, 1);
  for (auto _ : state) {
    rollout.Run(d.get(), controls, 150, 5);
    benchmark::DoNotOptimize(d->qpos);
  }
  state.counters["nv"] = cm.model->nv;
  state.counters["ncon_end"] = d->ncon;
}
BENCHMARK(BM_ModelRollout)->ArgName("gym_mesh")->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// Median of a few timed rollouts, for the ratio line printed after the benchmarks.
double MedianRolloutSeconds(bool gym) {
  const ComparedModel cm = MakeComparedModel(gym);
  const MocapRollout rollout(cm.model.get(), cm.prefix, cm.gym);
  MjDataPtr d = MakeMjData(*cm.model);
  const Eigen::VectorXd controls = RandomControls(35, 1);
  std::vector<double> t;
  for (int i = 0; i < 9; ++i) {
    const auto start = std::chrono::steady_clock::now();
    rollout.Run(d.get(), controls, 150, 5);
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace
}  // namespace dempref

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--gym_assets=", 13) == 0) dempref::g_gym_assets = argv[i] + 13;
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (dempref::GymFetchAssetsPresent(dempref::g_gym_assets)) {
    const double ours = dempref::MedianRolloutSeconds(false),
                 gym = dempref::MedianRolloutSeconds(true);
    std::printf(
        "150-step rollout, median of 9: primitive model %.0f us, gym mesh model %.0f us, ratio "
        "mesh/primitive %.2f\n",
        ours * 1e6, gym * 1e6, gym / ours);
  } else {
    std::printf("gym Fetch assets not found in %s: no model comparison\n",
                dempref::g_gym_assets.c_str());
  }
  return 0;
}
