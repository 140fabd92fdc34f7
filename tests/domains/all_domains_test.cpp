// One test over every domain MakeDomain knows (Crocoddyl's factory-driven numdiff tests): the
// interface contract, repeatability, and Jacobians against central differences of Features().

#include <gtest/gtest.h>

#include <random>
#include <thread>

#include "domains/domain.hpp"
#include "domains/trajectory_io.hpp"

namespace dempref {
namespace {

class AllDomains : public ::testing::TestWithParam<std::string> {};

// Controls in the middle `spread` of the box (away from the bounds, so central differences stay
// inside).
Eigen::VectorXd RandomControls(const Domain& d, std::mt19937_64& rng, double spread = 0.8) {
  Eigen::VectorXd lo(d.ControlDim()), hi(d.ControlDim()), x(d.ControlDim());
  d.ControlBounds(lo, hi);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < x.size(); ++i)
    x[i] = lo[i] + (hi[i] - lo[i]) * (0.5 + spread * (u(rng) - 0.5));
  return x;
}

TEST_P(AllDomains, InterfaceContractHolds) {
  const auto domain = MakeDomain(GetParam());
  EXPECT_EQ(domain->Name(), GetParam());
  EXPECT_EQ(static_cast<int>(domain->FeatureNames().size()), domain->FeatureDim());
  EXPECT_EQ(domain->DefaultScenario().size(), domain->ScenarioDim());
  // Options round-trip through MakeDomain.
  const auto again = MakeDomain(GetParam(), domain->Options());
  EXPECT_EQ(again->Options(), domain->Options());
  EXPECT_NO_THROW(MakeDomain(GetParam(), domain->DemonstrationOptions()));
  EXPECT_THROW(MakeDomain(GetParam(), {{"no_such_option", 1}}), std::invalid_argument);
  auto ws = domain->MakeWorkspace();
  std::mt19937_64 rng(1);
  const Eigen::VectorXd c = RandomControls(*domain, rng);
  const Trajectory t = domain->Rollout(*ws, domain->DefaultScenario(), c);
  EXPECT_EQ(t.domain, GetParam());
  EXPECT_EQ(t.features.size(), domain->FeatureDim());
  EXPECT_EQ(t.states.cols(), domain->StateDim());
  EXPECT_GT(t.states.rows(), 0);
  EXPECT_NO_THROW(ValidateTrajectory(*domain, t, "rollout"));
  const nlohmann::json viewer = domain->ViewerJson(t);
  EXPECT_TRUE(viewer.is_object());
  EXPECT_FALSE(viewer.empty());
}

TEST_P(AllDomains, RolloutsAreBitForBitRepeatableAcrossWorkspacesAndThreads) {
  const auto domain = MakeDomain(GetParam());
  std::mt19937_64 rng(2);
  const Eigen::VectorXd c = RandomControls(*domain, rng);
  const Eigen::VectorXd s = domain->DefaultScenario();
  auto ws = domain->MakeWorkspace();
  const Trajectory first = domain->Rollout(*ws, s, c);
  const Trajectory again = domain->Rollout(*ws, s, c);
  Trajectory threaded;
  std::thread([&] {
    auto other = domain->MakeWorkspace();
    threaded = domain->Rollout(*other, s, c);
  }).join();
  EXPECT_EQ(first.features, again.features);
  EXPECT_EQ(first.states, again.states);
  EXPECT_EQ(first.features, threaded.features);
  EXPECT_EQ(first.states, threaded.states);
}

TEST_P(AllDomains, JacobiansAgreeWithCentralDifferencesOfFeatures) {
  const auto domain = MakeDomain(GetParam());
  auto ws = domain->MakeWorkspace();
  std::mt19937_64 rng(3);
  const Eigen::VectorXd s = domain->DefaultScenario();
  const int f = domain->FeatureDim();
  // Physics domains difference their rollouts themselves; compare with independent central
  // differences at a step their dynamics resolve (the lander's observations are float32; the arm's
  // contacts make derivatives local, see domains/fetch).
  const bool analytic = GetParam() == "driver";
  const double h = GetParam() == "lander" ? 2e-3 : 1e-6;
  const double spread = GetParam() == "fetch" ? 0.3 : 0.8;
  int checked = 0, agreeing = 0;
  const int trials = GetParam() == "fetch" ? 1 : 3;  // a Fetch rollout is 3000 physics steps
  for (int trial = 0; trial < trials; ++trial) {
    const Eigen::VectorXd c = RandomControls(*domain, rng, spread);
    Eigen::VectorXd phi(f), plus(f), minus(f), direct(f);
    Eigen::MatrixXd js(f, domain->ScenarioDim()), jc(f, domain->ControlDim());
    domain->FeaturesAndJacobians(*ws, s, c, phi, js, jc);
    domain->Features(*ws, s, c, direct);
    EXPECT_EQ(phi, direct) << "features from the Jacobian call differ";
    for (int i = 0; i < c.size(); ++i) {
      Eigen::VectorXd cp = c, cm = c;
      cp[i] += h;
      cm[i] -= h;
      domain->Features(*ws, s, cp, plus);
      domain->Features(*ws, s, cm, minus);
      const Eigen::VectorXd num = (plus - minus) / (2 * h);
      const double scale = 1.0 + num.norm();
      ++checked;
      if ((num - jc.col(i)).norm() <= (analytic ? 1e-5 : 0.05) * scale) ++agreeing;
    }
  }
  // Rollouts with contacts and engine thresholds are piecewise smooth: a difference may straddle a
  // kink, so physics domains must agree on nearly every column, the analytic one on all.
  if (analytic) {
    EXPECT_EQ(agreeing, checked);
  } else {
    EXPECT_GE(agreeing, static_cast<int>(0.85 * checked)) << agreeing << " of " << checked;
  }
}

// Domain::FeaturesAndJacobians checks every size for every domain, before any rollout, and names
// the domain, the argument and the size it wanted.
TEST_P(AllDomains, JacobianShapesAreCheckedOnceForEveryDomain) {
  const auto domain = MakeDomain(GetParam());
  auto ws = domain->MakeWorkspace();
  const int f = domain->FeatureDim(), s = domain->ScenarioDim(), c = domain->ControlDim();
  std::mt19937_64 rng(4);
  const Eigen::VectorXd scenario = domain->DefaultScenario();
  const Eigen::VectorXd controls = RandomControls(*domain, rng);
  Eigen::VectorXd phi(f);
  Eigen::MatrixXd js(f, s), jc(f, c);
  const auto expect_refused = [&](const char* argument, const Eigen::VectorXd& sc,
                                  const Eigen::VectorXd& u, Eigen::VectorXd& features,
                                  Eigen::MatrixXd& d_scenario, Eigen::MatrixXd& d_controls) {
    try {
      domain->FeaturesAndJacobians(*ws, sc, u, features, d_scenario, d_controls);
      ADD_FAILURE() << argument << ": wrong size accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(GetParam()), std::string::npos) << what;
      EXPECT_NE(what.find(std::string(": ") + argument + " "), std::string::npos) << what;
      EXPECT_NE(what.find("expected"), std::string::npos) << what;
    }
  };
  const Eigen::VectorXd long_scenario = Eigen::VectorXd::Zero(s + 1);
  const Eigen::VectorXd short_controls = controls.head(c - 1);
  Eigen::VectorXd long_phi(f + 1);
  Eigen::MatrixXd js_wide(f, s + 1), js_tall(f + 1, s), jc_narrow(f, c - 1), jc_short(f - 1, c);
  expect_refused("scenario", long_scenario, controls, phi, js, jc);
  expect_refused("controls", scenario, short_controls, phi, js, jc);
  expect_refused("features", scenario, controls, long_phi, js, jc);
  expect_refused("d_scenario", scenario, controls, phi, js_wide, jc);
  expect_refused("d_scenario", scenario, controls, phi, js_tall, jc);
  expect_refused("d_controls", scenario, controls, phi, js, jc_narrow);
  expect_refused("d_controls", scenario, controls, phi, js, jc_short);
  EXPECT_NO_THROW(domain->FeaturesAndJacobians(*ws, scenario, controls, phi, js, jc));
}

INSTANTIATE_TEST_SUITE_P(Domains, AllDomains, ::testing::ValuesIn(DomainNames()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

}  // namespace
}  // namespace dempref
