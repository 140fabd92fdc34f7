#include "domains/lander/lander_domain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <thread>

#include "tests/domains/lander/lander_test_util.hpp"

namespace dempref {
namespace {

using C = LanderConstants;
const Eigen::VectorXd kNoScenario(0);

Eigen::VectorXd RandomControls(std::uint64_t seed, int size) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::VectorXd u(size);
  for (int i = 0; i < size; ++i) u[i] = uniform(rng);
  return u;
}

// Keeps the lander airborne for a while: gentle main engine, side engine mostly below threshold.
Eigen::VectorXd HoverControls(std::uint64_t seed, int chunks) {
  Eigen::VectorXd u = RandomControls(seed, 2 * chunks);
  for (int c = 0; c < chunks; ++c) {
    u[2 * c] = 0.15 + 0.1 * u[2 * c];
    u[2 * c + 1] *= 0.6;
  }
  return u;
}

Eigen::Vector4d FeaturesOf(const Domain& domain, DomainWorkspace& ws, const Eigen::VectorXd& u) {
  Eigen::VectorXd phi(4);
  domain.Features(ws, kNoScenario, u, phi);
  return phi;
}

Eigen::MatrixXd JacobianOf(const Domain& domain, DomainWorkspace& ws, const Eigen::VectorXd& u,
                           Eigen::VectorXd* features = nullptr) {
  Eigen::VectorXd phi(4);
  Eigen::MatrixXd d_scenario(4, 0);
  Eigen::MatrixXd d_controls(4, domain.ControlDim());
  domain.FeaturesAndJacobians(ws, kNoScenario, u, phi, d_scenario, d_controls);
  if (features != nullptr) *features = phi;
  return d_controls;
}

LanderDomain MakeDomain(const nlohmann::json& options) {
  return LanderDomain(LanderOptionsFromJson(options));
}

TEST(LanderDomainTest, InterfaceShape) {
  const LanderDomain domain{LanderOptions{}};
  EXPECT_EQ(domain.Name(), "lander");
  EXPECT_EQ(domain.FeatureDim(), 4);
  EXPECT_EQ(domain.FeatureNames(),
            (std::vector<std::string>{"distance_to_pad", "angle", "velocity", "final_distance"}));
  EXPECT_EQ(domain.ScenarioDim(), 0);
  EXPECT_EQ(domain.ControlDim(), 20);
  EXPECT_EQ(domain.StateDim(), 8);
  EXPECT_EQ(domain.DefaultScenario().size(), 0);
  Eigen::VectorXd lower(20), upper(20);
  domain.ControlBounds(lower, upper);
  EXPECT_TRUE((lower.array() == -1.0).all());
  EXPECT_TRUE((upper.array() == 1.0).all());
  Eigen::VectorXd empty_lower(0), empty_upper(0);
  EXPECT_NO_THROW(domain.ScenarioBounds(empty_lower, empty_upper));
  Eigen::VectorXd wrong(3);
  EXPECT_THROW(domain.ControlBounds(wrong, upper), std::invalid_argument);
  EXPECT_EQ(MakeDomain({{"chunks", 5}}).ControlDim(), 10);
}

TEST(LanderDomainTest, RolloutStoresStatesFromTheResetObservation) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd u = HoverControls(1, 10);
  const Trajectory t = domain.Rollout(*ws, kNoScenario, u);
  EXPECT_EQ(t.domain, "lander");
  EXPECT_EQ(t.scenario.size(), 0);
  EXPECT_EQ(t.controls, u);
  ASSERT_GE(t.states.rows(), 2);
  ASSERT_LE(t.states.rows(), 151);
  EXPECT_EQ(t.states.cols(), 8);
  // s0 is the observation after reset()'s zero-action step, whatever the controls.
  LanderWorld world(domain.scenario());
  world.Step(0.0, 0.0);
  Eigen::VectorXd s0(8);
  world.Observe(s0.data());
  EXPECT_EQ(Eigen::VectorXd(t.states.row(0).transpose()), s0);
  EXPECT_EQ(t.features, FeaturesOf(domain, *ws, u));
}

TEST(LanderDomainTest, RolloutEqualsAFreshlyBuiltWorld) {
  // Rollouts restore the model's post-reset snapshot instead of rebuilding; that must not show.
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  for (const Eigen::VectorXd& u : {HoverControls(81, 10), RandomControls(82, 20)}) {
    const Trajectory t = domain.Rollout(*ws, kNoScenario, u);
    LanderWorld world(domain.scenario());
    world.Step(0.0, 0.0);
    Eigen::MatrixXd states(151, 8);
    Eigen::VectorXd s0(8);
    world.Observe(s0.data());
    states.row(0) = s0.transpose();
    int n = 1;
    for (int step = 0; step < 150; ++step, ++n) {
      const int chunk = step / 15;
      world.Step(u[2 * chunk], u[2 * chunk + 1]);
      Eigen::VectorXd s(8);
      world.Observe(s.data());
      states.row(n) = s.transpose();
      if (world.Termination() != LanderTermination::kRunning) {
        ++n;
        break;
      }
    }
    EXPECT_EQ(t.states, Eigen::MatrixXd(states.topRows(n)));
  }
}

TEST(LanderDomainTest, FreeFallStopsAtTheCrash) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  const LanderRollout r = domain.Simulate(*ws, Eigen::VectorXd::Zero(20));
  EXPECT_EQ(r.termination, LanderTermination::kCrashed);
  EXPECT_EQ(r.trajectory.states.rows(), 59);
  EXPECT_LT(r.trajectory.states.rows(), 1 + domain.options().steps);
}

TEST(LanderDomainTest, RolloutsAreBitForBitRepeatableAcrossWorkspacesAndThreads) {
  const LanderDomain domain{LanderOptions{}};
  std::vector<Eigen::VectorXd> controls;
  for (int k = 0; k < 4; ++k)
    controls.push_back(k % 2 ? RandomControls(10 + k, 20) : HoverControls(10 + k, 10));
  auto run_all = [&](std::vector<Trajectory>* out) {
    auto ws = domain.MakeWorkspace();
    for (const auto& u : controls) out->push_back(domain.Rollout(*ws, kNoScenario, u));
    for (const auto& u : controls)
      out->push_back(domain.Rollout(*ws, kNoScenario, u));  // reused workspace
  };
  std::vector<Trajectory> a, b, c;
  run_all(&a);
  std::thread ta(run_all, &b);
  std::thread tb(run_all, &c);
  ta.join();
  tb.join();
  ASSERT_EQ(a.size(), 8u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].states, b[i].states) << i;
    EXPECT_EQ(a[i].states, c[i].states) << i;
    EXPECT_EQ(a[i].features, b[i].features) << i;
    EXPECT_EQ(a[i].features, c[i].features) << i;
    EXPECT_EQ(a[i].states, a[(i + 4) % 8].states) << i;
  }
  // A second domain instance with the same options is the same model.
  const LanderDomain twin{LanderOptions{}};
  auto ws = twin.MakeWorkspace();
  EXPECT_EQ(twin.Rollout(*ws, kNoScenario, controls[1]).features, a[1].features);
}

TEST(LanderDomainTest, FeaturesOfAHandMadeTrajectory) {
  // Ten states at the pad origin, upright and still: distance -15, angle 15, velocity -10 on the
  // states not masked; final distance -30.
  Eigen::MatrixXd still = Eigen::MatrixXd::Zero(10, 8);
  const Eigen::Vector4d correct = LanderFeatures(still, false);
  EXPECT_DOUBLE_EQ(correct[0], -15.0);
  EXPECT_DOUBLE_EQ(correct[1], 15.0);
  EXPECT_DOUBLE_EQ(correct[2], -10.0 * 7 / 10);  // states 0, 1, 2 (i <= 10/5) are masked
  EXPECT_DOUBLE_EQ(correct[3], -30.0);
  EXPECT_DOUBLE_EQ(LanderFeatures(still, true)[2], -10.0 * 9 / 10);  // bug: only s0 masked

  // Two states: (x, y) = (3, 4) -> |p| = 5, angle -0.5, speed |(6, 8)| = 10, then the origin.
  Eigen::MatrixXd two = Eigen::MatrixXd::Zero(2, 8);
  two.row(0) << 3, 4, 6, 8, -0.5, 0.1, 0, 1;
  const Eigen::Vector4d phi = LanderFeatures(two, false);
  // A few ulps: clang and GCC round exp() and the sums apart in the last bit.
  EXPECT_DOUBLE_EQ(phi[0], (-15 * std::exp(-5.0) - 15) / 2);
  EXPECT_DOUBLE_EQ(phi[1], (15 * std::exp(-0.5) + 15) / 2);
  EXPECT_DOUBLE_EQ(phi[2], (0.0 - 10.0) / 2);  // 2/5 = 0: only s0 masked, s1 is still at rest
  EXPECT_DOUBLE_EQ(phi[3], -30.0);
  EXPECT_THROW(LanderFeatures(Eigen::MatrixXd(0, 8), false), std::invalid_argument);
  EXPECT_THROW(LanderFeatures(Eigen::MatrixXd(3, 7), false), std::invalid_argument);
}

// The formulas of reference facts §3, written out independently of the implementation.
Eigen::Vector4d ByHand(const Eigen::MatrixXd& s, bool bug) {
  const int n = static_cast<int>(s.rows());
  Eigen::Vector4d phi = Eigen::Vector4d::Zero();
  for (int i = 0; i < n; ++i) {
    phi[0] += -15 * std::exp(-std::hypot(s(i, 0), s(i, 1))) / n;
    phi[1] += 15 * std::exp(-std::abs(s(i, 4))) / n;
    const bool masked = bug ? i == 0 : i <= n / 5;
    if (!masked) phi[2] += -10 * std::exp(-std::hypot(s(i, 2), s(i, 3))) / n;
  }
  phi[3] = -30 * std::exp(-std::hypot(s(n - 1, 0), s(n - 1, 1)));
  return phi;
}

TEST(LanderDomainTest, FeaturesMatchTheFormulasOnRollouts) {
  for (bool bug : {false, true}) {
    const LanderDomain domain = MakeDomain({{"reproduce_velocity_mask_bug", bug}});
    auto ws = domain.MakeWorkspace();
    for (const Eigen::VectorXd& u : {Eigen::VectorXd(Eigen::VectorXd::Zero(20)),
                                     HoverControls(3, 10), RandomControls(4, 20)}) {
      const Trajectory t = domain.Rollout(*ws, kNoScenario, u);
      const Eigen::Vector4d expected = ByHand(t.states, bug);
      for (int k = 0; k < 4; ++k)
        EXPECT_NEAR(t.features[k], expected[k], 1e-12) << "feature " << k << " bug " << bug;
    }
  }
  // The two velocity masks differ exactly by the states 1..N/5.
  const LanderDomain fixed{LanderOptions{}};
  const LanderDomain buggy = MakeDomain({{"reproduce_velocity_mask_bug", true}});
  auto ws = fixed.MakeWorkspace();
  auto ws_bug = buggy.MakeWorkspace();
  const Eigen::VectorXd u = HoverControls(5, 10);
  const Trajectory t = fixed.Rollout(*ws, kNoScenario, u);
  const Trajectory tb = buggy.Rollout(*ws_bug, kNoScenario, u);
  const int n = static_cast<int>(t.states.rows());
  double early = 0.0;
  for (int i = 1; i <= n / 5; ++i)
    early += -10 * std::exp(-std::hypot(t.states(i, 2), t.states(i, 3))) / n;
  EXPECT_NEAR(tb.features[2] - t.features[2], early, 1e-12);
  EXPECT_EQ(tb.features.head<2>(), t.features.head<2>());
}

TEST(LanderDomainTest, JacobianEqualsCentralDifferencesOfFullRollouts) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  const double h = domain.options().fd_step;
  for (const Eigen::VectorXd& u : {HoverControls(21, 10), RandomControls(22, 20)}) {
    Eigen::VectorXd phi;
    const Eigen::MatrixXd jacobian = JacobianOf(domain, *ws, u, &phi);
    EXPECT_EQ(phi, FeaturesOf(domain, *ws, u));
    for (int j = 0; j < 20; ++j) {
      Eigen::VectorXd up = u, down = u;
      up[j] += h;
      down[j] -= h;
      const Eigen::Vector4d column =
          (FeaturesOf(domain, *ws, up) - FeaturesOf(domain, *ws, down)) / (up[j] - down[j]);
      for (int k = 0; k < 4; ++k) {
        EXPECT_NEAR(jacobian(k, j), column[k], 1e-9 * (1 + std::abs(column[k])))
            << "entry " << k << ", " << j;
      }
    }
  }
}

TEST(LanderDomainTest, JacobianIsOneSidedAtTheBoundsAndZeroAfterTheEnd) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  const double h = domain.options().fd_step;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(20);  // free fall: 58 steps, chunks 4..9 never act
  u[0] = 1.0;
  u[3] = -1.0;
  const Eigen::MatrixXd jacobian = JacobianOf(domain, *ws, u);
  const int states = static_cast<int>(domain.Rollout(*ws, kNoScenario, u).states.rows());
  const int last_active_chunk = (states - 2) / 15;
  ASSERT_LT(last_active_chunk, 9);
  EXPECT_TRUE((jacobian.rightCols(20 - 2 * (last_active_chunk + 1)).array() == 0.0).all());
  EXPECT_GT(jacobian.col(2 * last_active_chunk).norm(), 0.0);

  Eigen::VectorXd down = u;
  down[0] -= h;  // u[0] = 1 can only move down
  const Eigen::Vector4d backward =
      (FeaturesOf(domain, *ws, u) - FeaturesOf(domain, *ws, down)) / (u[0] - down[0]);
  EXPECT_TRUE(jacobian.col(0).isApprox(backward, 1e-9))
      << jacobian.col(0).transpose() << " vs " << backward.transpose();
  Eigen::VectorXd up = u;
  up[3] += h;  // u[3] = -1 can only move up
  const Eigen::Vector4d forward =
      (FeaturesOf(domain, *ws, up) - FeaturesOf(domain, *ws, u)) / (up[3] - u[3]);
  EXPECT_TRUE(jacobian.col(3).isApprox(forward, 1e-9) ||
              (jacobian.col(3).norm() == 0 && forward.norm() == 0));
}

TEST(LanderDomainTest, ForwardSchemeUsesTheBasePoint) {
  const LanderDomain domain = MakeDomain({{"fd_scheme", "forward"}, {"fd_step", 0.004}});
  auto ws = domain.MakeWorkspace();
  const Eigen::VectorXd u = HoverControls(31, 10);
  const Eigen::MatrixXd jacobian = JacobianOf(domain, *ws, u);
  const Eigen::Vector4d base = FeaturesOf(domain, *ws, u);
  for (int j : {0, 1, 6, 11}) {
    Eigen::VectorXd up = u;
    up[j] += 0.004;
    const Eigen::Vector4d column = (FeaturesOf(domain, *ws, up) - base) / (up[j] - u[j]);
    EXPECT_TRUE(jacobian.col(j).isApprox(column, 1e-9) || (jacobian.col(j) - column).norm() < 1e-12)
        << j;
  }
}

TEST(LanderDomainTest, SnapshotRestartsEqualReplaysFromReset) {
  // Large steps make every perturbed rollout differ a lot from the base one (other crash sites,
  // landings); the heuristic landing puts chunk starts into contact-rich states and Box2D's sleep.
  const LanderScenario landing_scenario = MakeLanderScenario(77, 250);
  const std::vector<std::pair<nlohmann::json, Eigen::VectorXd>> cases = {
      {{{"fd_step", 0.3}}, RandomControls(41, 20)},
      {{{"fd_step", 0.3}}, HoverControls(42, 10)},
      {{{"fd_step", 1e-3}}, HoverControls(43, 10)},
      {{{"fd_step", 0.2}, {"steps", 250}, {"chunks", 50}},
       lander_test::HeuristicChunkControls(landing_scenario, 250, 50)}};
  for (const auto& [options, u] : cases) {
    nlohmann::json replay_options = options;
    replay_options["jacobian_restart"] = "replay";
    const LanderDomain snapshot = MakeDomain(options);
    const LanderDomain replay = MakeDomain(replay_options);
    auto ws_s = snapshot.MakeWorkspace();
    auto ws_r = replay.MakeWorkspace();
    Eigen::VectorXd phi_s, phi_r;
    const Eigen::MatrixXd j_s = JacobianOf(snapshot, *ws_s, u, &phi_s);
    const Eigen::MatrixXd j_r = JacobianOf(replay, *ws_r, u, &phi_r);
    EXPECT_EQ(phi_s, phi_r) << options.dump();
    EXPECT_EQ(j_s, j_r) << options.dump();
    EXPECT_GT(j_s.norm(), 0.0);
  }
  // The landing case really rests on its legs at chunk starts. (Only leg 0 reports contact: leg 1
  // stands on the pad's middle vertex x = 10, touching two edges, and gym clears the flag when one
  // of the two contacts ends.)
  const LanderDomain domain = MakeDomain({{"steps", 250}, {"chunks", 50}});
  auto ws = domain.MakeWorkspace();
  const LanderRollout r = domain.Simulate(*ws, cases.back().second);
  EXPECT_EQ(r.termination, LanderTermination::kAsleep);
  int boundaries_on_legs = 0;
  for (int t = 0; t + 1 < r.trajectory.states.rows(); t += 5) {
    boundaries_on_legs += r.trajectory.states(t, 6) == 1.0 || r.trajectory.states(t, 7) == 1.0;
  }
  EXPECT_GE(boundaries_on_legs, 5);
}

TEST(LanderDomainTest, JacobianThreadsGiveTheSameJacobian) {
  const Eigen::VectorXd u = HoverControls(51, 10);
  const LanderDomain one{LanderOptions{}};
  auto ws1 = one.MakeWorkspace();
  const Eigen::MatrixXd reference = JacobianOf(one, *ws1, u);
  for (int threads : {2, 3}) {
    const LanderDomain many = MakeDomain({{"jacobian_threads", threads}});
    auto ws = many.MakeWorkspace();
    EXPECT_EQ(JacobianOf(many, *ws, u), reference) << threads << " threads";
    EXPECT_EQ(JacobianOf(many, *ws, u), reference) << threads << " threads, reused workspace";
  }
  // Workspaces on two threads at once, each spreading its Jacobian over two more.
  const LanderDomain two = MakeDomain({{"jacobian_threads", 2}});
  Eigen::MatrixXd a, b;
  std::thread ta([&] {
    auto ws = two.MakeWorkspace();
    a = JacobianOf(two, *ws, u);
  });
  std::thread tb([&] {
    auto ws = two.MakeWorkspace();
    b = JacobianOf(two, *ws, u);
  });
  ta.join();
  tb.join();
  EXPECT_EQ(a, reference);
  EXPECT_EQ(b, reference);
}

TEST(LanderDomainTest, OtherSeedsAreOtherScenarios) {
  const LanderDomain a = MakeDomain({{"seed", 5}});
  const LanderDomain b = MakeDomain({{"seed", 5}});
  const LanderDomain c{LanderOptions{}};
  auto wa = a.MakeWorkspace();
  auto wb = b.MakeWorkspace();
  auto wc = c.MakeWorkspace();
  const Eigen::VectorXd u = HoverControls(61, 10);
  EXPECT_EQ(a.Rollout(*wa, kNoScenario, u).states, b.Rollout(*wb, kNoScenario, u).states);
  EXPECT_NE(a.Rollout(*wa, kNoScenario, u).states.row(0),
            c.Rollout(*wc, kNoScenario, u).states.row(0));
}

TEST(LanderDomainTest, BadInputsAreRejectedWithAReason) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  Eigen::VectorXd phi(4);
  EXPECT_THROW(domain.Features(*ws, kNoScenario, Eigen::VectorXd::Zero(19), phi),
               std::invalid_argument);
  EXPECT_THROW(domain.Features(*ws, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(20), phi),
               std::invalid_argument);
  Eigen::VectorXd nan_controls = Eigen::VectorXd::Zero(20);
  nan_controls[7] = std::nan("");
  try {
    domain.Features(*ws, kNoScenario, nan_controls, phi);
    ADD_FAILURE() << "NaN accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controls[7]"), std::string::npos) << e.what();
  }
  Eigen::VectorXd short_phi(3);
  EXPECT_THROW(domain.Features(*ws, kNoScenario, Eigen::VectorXd::Zero(20), short_phi),
               std::invalid_argument);
  Eigen::MatrixXd d_scenario(4, 0), wrong_controls(4, 19);
  EXPECT_THROW(domain.FeaturesAndJacobians(*ws, kNoScenario, Eigen::VectorXd::Zero(20), phi,
                                           d_scenario, wrong_controls),
               std::invalid_argument);
  // A workspace belongs to the domain instance that made it.
  const LanderDomain other = MakeDomain({{"seed", 3}});
  auto foreign = other.MakeWorkspace();
  EXPECT_THROW(domain.Features(*foreign, kNoScenario, Eigen::VectorXd::Zero(20), phi),
               std::invalid_argument);
  class AlienWorkspace : public DomainWorkspace {};
  AlienWorkspace alien;
  EXPECT_THROW(domain.Features(alien, kNoScenario, Eigen::VectorXd::Zero(20), phi),
               std::invalid_argument);
}

TEST(LanderDomainTest, ViewerJsonDrawsEveryStoredState) {
  const LanderDomain domain{LanderOptions{}};
  auto ws = domain.MakeWorkspace();
  const Trajectory t = domain.Rollout(*ws, kNoScenario, HoverControls(71, 10));
  const nlohmann::json v = domain.ViewerJson(t);
  EXPECT_EQ(v["domain"], "lander");
  EXPECT_TRUE(v["states_match"].get<bool>());
  EXPECT_EQ(v["terrain"].size(), 11u);
  EXPECT_DOUBLE_EQ(v["helipad"]["x1"].get<double>(), 8.0);
  EXPECT_DOUBLE_EQ(v["helipad"]["x2"].get<double>(), 12.0);
  EXPECT_DOUBLE_EQ(v["terrain"][5][1].get<double>(), domain.scenario().smooth_y[5]);
  ASSERT_EQ(v["frames"].size(), static_cast<std::size_t>(t.states.rows()));
  for (std::size_t i = 0; i < v["frames"].size(); i += 10) {
    const nlohmann::json& frame = v["frames"][i];
    ASSERT_EQ(frame["lander"].size(), 6u);
    ASSERT_EQ(frame["legs"].size(), 2u);
    EXPECT_EQ(frame["legs"][0].size(), 4u);
    EXPECT_EQ(frame["legs"][1].size(), 4u);
    // The hull's top-left vertex (-14, 17) px sits where the state's pose puts it.
    const double x = t.states(i, 0) * C::kWorldW / 2 + C::kWorldW / 2;
    const double y =
        t.states(i, 1) * C::kWorldH / 2 + domain.scenario().helipad_y + C::kLegDownPx / C::kScale;
    const double a = t.states(i, 4);
    const double vx = -14 / C::kScale, vy = 17 / C::kScale;
    EXPECT_NEAR(frame["lander"][0][0].get<double>(), x + std::cos(a) * vx - std::sin(a) * vy, 1e-5)
        << i;
    EXPECT_NEAR(frame["lander"][0][1].get<double>(), y + std::sin(a) * vx + std::cos(a) * vy, 1e-5)
        << i;
    // Legs hang off the sides: leg 0 (gym's legs[0]) on the +x side of the lander.
    const double leg0_x = frame["legs"][0][0][0].get<double>();
    const double leg1_x = frame["legs"][1][0][0].get<double>();
    EXPECT_GT(leg0_x, leg1_x) << i;
  }
  Trajectory edited = t;
  edited.states(3, 1) += 0.5;
  EXPECT_FALSE(domain.ViewerJson(edited)["states_match"].get<bool>());
  Trajectory foreign = t;
  foreign.domain = "driver";
  EXPECT_THROW(domain.ViewerJson(foreign), std::invalid_argument);
  const nlohmann::json crash =
      domain.ViewerJson(domain.Rollout(*ws, kNoScenario, Eigen::VectorXd::Zero(20)));
  EXPECT_EQ(crash["termination"], "crashed");
  EXPECT_EQ(crash["frames"].size(), 59u);
}

}  // namespace
}  // namespace dempref
