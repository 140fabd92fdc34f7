#include "domains/driver/driver_domain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace dempref {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::VectorXd RandomIn(const Domain& d, bool scenario, std::mt19937_64& rng) {
  const int n = scenario ? d.ScenarioDim() : d.ControlDim();
  Eigen::VectorXd lo(n), hi(n), x(n);
  scenario ? d.ScenarioBounds(lo, hi) : d.ControlBounds(lo, hi);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < n; ++i) x[i] = lo[i] + (hi[i] - lo[i]) * u(rng);
  return x;
}

TEST(DriverDomain, OneEulerStepFollowsTheReferenceEquations) {
  const CarState x(0.1, -0.2, 1.2, 0.5);
  const Eigen::Vector2d u(0.3, -0.4);
  const CarState next = DriverCarStep(x, u, 0.1, 1.0);
  EXPECT_DOUBLE_EQ(next[0], 0.1 + 0.1 * 0.5 * std::cos(1.2));
  EXPECT_DOUBLE_EQ(next[1], -0.2 + 0.1 * 0.5 * std::sin(1.2));
  EXPECT_DOUBLE_EQ(next[2], 1.2 + 0.1 * 0.5 * 0.3);
  EXPECT_DOUBLE_EQ(next[3], 0.5 + 0.1 * (-0.4 - 1.0 * 0.5));
}

TEST(DriverDomain, StateFeaturesMatchTheirFormulas) {
  const CarState agent(0.15, 0.3, 1.4, 0.6), other(0.17, 0.5, kPi / 2, 0.4);
  const Eigen::Vector4d phi = DriverStateFeatures(agent, other);
  EXPECT_DOUBLE_EQ(phi[0], std::exp(-30.0 * 0.02 * 0.02));  // nearest lane centre is 0.17
  EXPECT_DOUBLE_EQ(phi[1], -0.25 * 1.6 * 1.6);
  EXPECT_DOUBLE_EQ(phi[2], std::sin(1.4));
  EXPECT_DOUBLE_EQ(phi[3], std::exp(-(14.0 * 0.02 * 0.02 + 6.0 * 0.2 * 0.2)) - 1.0);
}

TEST(DriverDomain, StateFeatureDerivativesMatchCentralDifferences) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  for (int trial = 0; trial < 50; ++trial) {
    const CarState agent(u(rng), u(rng), 1.5 + u(rng), 0.5 + u(rng));
    const CarState other(u(rng), u(rng), 1.5 + u(rng), 0.5 + u(rng));
    Eigen::Matrix4d da, d_other;
    DriverStateFeatures(agent, other, &da, &d_other);
    const double h = 1e-6;
    for (int i = 0; i < 4; ++i) {
      CarState p = agent, m = agent;
      p[i] += h;
      m[i] -= h;
      const Eigen::Vector4d num =
          (DriverStateFeatures(p, other) - DriverStateFeatures(m, other)) / (2 * h);
      EXPECT_LT((num - da.col(i)).norm(), 1e-6) << "agent state " << i;
      p = other;
      m = other;
      p[i] += h;
      m[i] -= h;
      const Eigen::Vector4d num_o =
          (DriverStateFeatures(agent, p) - DriverStateFeatures(agent, m)) / (2 * h);
      EXPECT_LT((num_o - d_other.col(i)).norm(), 1e-6) << "other state " << i;
    }
  }
}

TEST(DriverDomain, FeaturesAreSumsOverTheStoredStates) {
  DriverDomain query(DriverOptions{});
  auto ws = query.MakeWorkspace();
  std::mt19937_64 rng(5);
  const Eigen::VectorXd s = RandomIn(query, true, rng), c = RandomIn(query, false, rng);
  const Trajectory t = query.Rollout(*ws, s, c);
  ASSERT_EQ(t.states.rows(), 10);
  // Queries store x0..x9: the first stored state is the scenario's initial state.
  EXPECT_EQ(t.states.row(0).head<4>().transpose(), s.head<4>());
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  for (int r = 0; r < 10; ++r) {
    sum += DriverStateFeatures(t.states.row(r).head<4>().transpose(),
                               t.states.row(r).tail<4>().transpose());
  }
  EXPECT_LT((sum - t.features).norm(), 1e-12);

  DriverDomain demo(DriverOptions::Demonstration());
  auto dws = demo.MakeWorkspace();
  const Trajectory d = demo.Rollout(*dws, demo.DefaultScenario(), Eigen::VectorXd::Zero(100));
  ASSERT_EQ(d.states.rows(), 50);
  // Demonstrations store x1..x50; with zero controls the other car decays by friction: v_t =
  // 0.4·0.9^t.
  EXPECT_NEAR(d.states(0, 7), 0.36, 1e-12);
  EXPECT_NEAR(d.states(49, 7), 0.4 * std::pow(0.9, 50), 1e-12);
}

void ExpectJacobiansMatchCentralDifferences(const DriverDomain& domain) {
  auto ws = domain.MakeWorkspace();
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd s = RandomIn(domain, true, rng), c = RandomIn(domain, false, rng);
    Eigen::VectorXd phi(4), plus(4), minus(4);
    Eigen::MatrixXd js(4, domain.ScenarioDim()), jc(4, domain.ControlDim());
    domain.FeaturesAndJacobians(*ws, s, c, phi, js, jc);
    domain.Features(*ws, s, c, plus);
    EXPECT_LT((phi - plus).norm(), 1e-12);
    const double h = 1e-6;
    for (int i = 0; i < s.size(); ++i) {
      Eigen::VectorXd sp = s, sm = s;
      sp[i] += h;
      sm[i] -= h;
      domain.Features(*ws, sp, c, plus);
      domain.Features(*ws, sm, c, minus);
      EXPECT_LT(((plus - minus) / (2 * h) - js.col(i)).norm(), 1e-5) << "scenario variable " << i;
    }
    for (int i = 0; i < c.size(); ++i) {
      Eigen::VectorXd cp = c, cm = c;
      cp[i] += h;
      cm[i] -= h;
      domain.Features(*ws, s, cp, plus);
      domain.Features(*ws, s, cm, minus);
      EXPECT_LT(((plus - minus) / (2 * h) - jc.col(i)).norm(), 1e-5) << "control " << i;
    }
  }
}

TEST(DriverDomain, QueryJacobiansMatchCentralDifferences) {
  ExpectJacobiansMatchCentralDifferences(DriverDomain(DriverOptions{}));
}

TEST(DriverDomain, DemonstrationJacobiansMatchCentralDifferences) {
  ExpectJacobiansMatchCentralDifferences(DriverDomain(DriverOptions::Demonstration()));
}

TEST(DriverDomain, IncumbentStartsAtTheDemonstrationsStepFifteen) {
  DriverDomain demo(DriverOptions::Demonstration()), query(DriverOptions{});
  auto dws = demo.MakeWorkspace();
  std::mt19937_64 rng(2);
  const Eigen::VectorXd controls = RandomIn(demo, false, rng);
  const Trajectory d = demo.Rollout(*dws, demo.DefaultScenario(), controls);
  auto qws = query.MakeWorkspace();
  const Trajectory inc = query.IncumbentFromDemonstration(*qws, d);
  // Demonstration row r holds x_{r+1}, so x15 is row 14; the incumbent stores x15..x24.
  EXPECT_LT((inc.states.row(0) - d.states.row(14)).norm(), 1e-12);
  EXPECT_LT((inc.states.row(9) - d.states.row(23)).norm(), 1e-12);
  EXPECT_EQ(inc.controls, controls.segment(30, 20));
}

TEST(DriverDomain, OptionsRoundTripAndBadOptionsNameTheKey) {
  const DriverOptions demo = DriverOptions::Demonstration();
  const DriverOptions back = DriverOptions::FromJson(demo.ToJson());
  EXPECT_EQ(back.steps, 50);
  EXPECT_FALSE(back.store_initial_state);
  auto error_of = [](const nlohmann::json& json) -> std::string {
    try {
      DriverOptions::FromJson(json);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_EQ(error_of({{"stepz", 3}}),
            "driver_options: unknown key \"stepz\", did you mean \"steps\"? (valid keys: steps, "
            "store_initial_state, "
            "dt, friction)");
  EXPECT_EQ(error_of({{"steps", 0}}),
            "driver_options.steps must be an integer in [1, 100000], got 0");
  EXPECT_EQ(error_of({{"steps", 4294967306LL}}),
            "driver_options.steps must be an integer in [1, 100000], got 4294967306");
  EXPECT_EQ(error_of({{"dt", "fast"}}), "driver_options.dt must be a number > 0, got \"fast\"");
  EXPECT_EQ(error_of({{"store_initial_state", 0}}),
            "driver_options.store_initial_state must be true or false, got 0");
  EXPECT_EQ(DriverOptions::FromJson(DriverOptions{}.ToJson()).ToJson(), DriverOptions{}.ToJson());
  DriverDomain d(DriverOptions{});
  auto ws = d.MakeWorkspace();
  Eigen::VectorXd phi(4);
  EXPECT_THROW(d.Features(*ws, Eigen::VectorXd::Zero(3), Eigen::VectorXd::Zero(20), phi),
               std::invalid_argument);
}

}  // namespace
}  // namespace dempref
