#include "domains/fetch/fetch_domain.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "scoped_temp_file.hpp"

namespace dempref {
namespace {

// Short horizons keep the suite fast; the physics per step is the same as the default 150 steps.
const nlohmann::json kShort = {{"steps", 30}, {"chunks", 5}};

Eigen::VectorXd RandomControls(const Domain& domain, unsigned seed, double scale = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::VectorXd x(domain.ControlDim());
  for (int i = 0; i < x.size(); ++i) x[i] = u(rng);
  return x;
}

const Eigen::VectorXd kNoScenario(0);

bool BitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

std::string OptionError(const nlohmann::json& options) {
  try {
    MakeFetchDomain(options);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(accepted)";
}

using testing::ScopedTempFile;

TEST(FetchOptions, DefaultsAreTheReferenceSettings) {
  const FetchOptions o;
  EXPECT_EQ(o.scene, "train");
  EXPECT_EQ(o.chunks, 5);
  EXPECT_EQ(o.steps, 150);
  EXPECT_TRUE(o.model_path.empty());
  EXPECT_EQ(o.jacobian_threads, 1);
  EXPECT_EQ(o.torso_lift, 0.38);
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
}

TEST(FetchOptions, JsonErrorsNameTheKeyAndTheValueAsWritten) {
  EXPECT_EQ(OptionError({{"chunk", 5}}),
            "fetch_options: unknown key \"chunk\", did you mean \"chunks\"? (valid keys: scene, "
            "chunks, steps, "
            "model_path, jacobian_threads, torso_lift, fd_scheme, fd_step)");
  EXPECT_EQ(OptionError({{"steps", "many"}}),
            "fetch_options.steps must be an integer in [1, 1000000], got \"many\"");
  EXPECT_EQ(OptionError({{"steps", 151}}),
            "fetch_options: steps (151) must be a multiple of chunks (5)");
  EXPECT_NE(OptionError({{"chunks", 0}}).find("fetch_options.chunks"), std::string::npos);
  EXPECT_EQ(OptionError({{"scene", "moon"}}),
            "fetch_options.scene must be one of \"train\", \"test\", got \"moon\"");
  EXPECT_NE(OptionError({{"scene", 3}}).find("fetch_options.scene"), std::string::npos);
  EXPECT_NE(OptionError({{"jacobian_threads", 0}}).find("fetch_options.jacobian_threads"),
            std::string::npos);
  EXPECT_EQ(OptionError({{"torso_lift", 0.5}}),
            "fetch_options.torso_lift must be a number in [0, 0.3861], got 0.5");
  EXPECT_NE(OptionError({{"fd_scheme", "backward"}}).find("fetch_options.fd_scheme"),
            std::string::npos);
  EXPECT_NE(OptionError({{"fd_step", -1.0}}).find("fetch_options.fd_step"), std::string::npos);
  EXPECT_EQ(OptionError({{"model_path", 7}}), "fetch_options.model_path must be a string, got 7");
  EXPECT_NE(OptionError(nlohmann::json::array({1, 2})).find("JSON object"), std::string::npos);
}

TEST(FetchOptions, OptionsRoundTripThroughMakeFetchDomain) {
  const nlohmann::json options = {{"scene", "test"},   {"chunks", 3},
                                  {"steps", 12},       {"jacobian_threads", 2},
                                  {"torso_lift", 0.2}, {"fd_scheme", "central"},
                                  {"fd_step", 1e-3}};
  const auto domain = MakeFetchDomain(options);
  const nlohmann::json echoed = domain->Options();
  for (const auto& [key, value] : options.items()) EXPECT_EQ(echoed.at(key), value) << key;
  EXPECT_EQ(MakeFetchDomain(echoed)->Options(), echoed);
  EXPECT_EQ(MakeFetchDomain(nlohmann::json::object())->Options(),
            FetchOptionsToJson(FetchOptions{}));
  EXPECT_EQ(MakeFetchDomain(nullptr)->Options(), FetchOptionsToJson(FetchOptions{}));
}

TEST(FetchDomain, SizesBoundsAndNames) {
  const auto domain = MakeFetchDomain({});
  EXPECT_EQ(domain->Name(), "fetch");
  EXPECT_EQ(domain->ControlDim(), 35);
  EXPECT_EQ(domain->StateDim(), 10);
  EXPECT_EQ(domain->ScenarioDim(), 0);
  EXPECT_EQ(domain->FeatureDim(), 3);
  EXPECT_EQ(domain->FeatureNames(), (std::vector<std::string>{"goal", "table", "obstacle"}));
  EXPECT_EQ(domain->DefaultScenario().size(), 0);
  Eigen::VectorXd lo(35), hi(35);
  domain->ControlBounds(lo, hi);
  EXPECT_TRUE((lo.array() == -1.0).all());
  EXPECT_TRUE((hi.array() == 1.0).all());
  Eigen::VectorXd wrong(3);
  EXPECT_THROW(domain->ControlBounds(wrong, wrong), std::invalid_argument);
}

TEST(FetchDomain, RolloutStoresTheStartStateAndOneStatePerStep) {
  const auto domain = MakeFetchDomain(kShort);
  auto ws = domain->MakeWorkspace();
  const Eigen::VectorXd u = RandomControls(*domain, 1);
  const Trajectory t = domain->Rollout(*ws, kNoScenario, u);
  EXPECT_EQ(t.domain, "fetch");
  EXPECT_EQ(t.states.rows(), 31);
  EXPECT_EQ(t.states.cols(), 10);
  EXPECT_TRUE(BitEqual(t.controls, u));
  EXPECT_EQ(t.scenario.size(), 0);
  const FetchScene scene = FetchTrainScene();
  for (int i = 0; i < 7; ++i) EXPECT_EQ(t.states(0, i), scene.arm_start[i]);
  EXPECT_TRUE(t.states.allFinite());
  // Something moved.
  EXPECT_GT((t.states.row(30) - t.states.row(0)).norm(), 1e-2);
}

TEST(FetchDomain, FeaturesAreTheAveragesOfTheFormulasOverTheStoredStates) {
  for (const char* scene_name : {"train", "test"}) {
    nlohmann::json options = kShort;
    options["scene"] = scene_name;
    const auto domain = MakeFetchDomain(options);
    auto ws = domain->MakeWorkspace();
    const Trajectory t = domain->Rollout(*ws, kNoScenario, RandomControls(*domain, 2));
    // Scene constants of the reference (facts §4), typed in here independently of the library.
    const bool train = std::string(scene_name) == "train";
    const Eigen::Vector3d goal =
        train ? Eigen::Vector3d(1.4, 0.5, 0.4) : Eigen::Vector3d(1.31, 1.06, 0.4);
    const Eigen::Vector3d box =
        train ? Eigen::Vector3d(1.55, 0.9, 0.53) : Eigen::Vector3d(1.6, 0.4, 0.53);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int r = 0; r < t.states.rows(); ++r) {
      const Eigen::Vector3d p = t.states.row(r).tail<3>().transpose();
      sum[0] += -25.0 * std::exp(-(p - goal).norm());
      sum[1] += -5.0 * std::exp(-std::abs(p[2] - 0.1));
      sum[2] += 40.0 * (1.0 - std::exp(-(p - box).norm()));
    }
    const Eigen::Vector3d expected = sum / static_cast<double>(t.states.rows());
    EXPECT_LT((t.features - expected).cwiseAbs().maxCoeff(), 1e-12) << scene_name;
    Eigen::VectorXd phi(3);
    domain->Features(*ws, kNoScenario, t.controls, phi);
    EXPECT_TRUE(BitEqual(phi, t.features)) << scene_name;
  }
}

TEST(FetchDomain, StateFeaturesAtKnownPoints) {
  const FetchScene scene = FetchTrainScene();
  const Eigen::Vector3d at_goal = FetchStateFeatures(scene.goal.center, scene);
  EXPECT_DOUBLE_EQ(at_goal[0], -25.0);
  EXPECT_DOUBLE_EQ(at_goal[1], -5.0 * std::exp(-0.3));  // goal z 0.4, table centre z 0.1
  EXPECT_DOUBLE_EQ(at_goal[2],
                   40.0 * (1.0 - std::exp(-std::sqrt(0.15 * 0.15 + 0.4 * 0.4 + 0.13 * 0.13))));
  const Eigen::Vector3d at_box = FetchStateFeatures(scene.obstacle.center, scene);
  EXPECT_DOUBLE_EQ(at_box[2], 0.0);
  EXPECT_DOUBLE_EQ(FetchStateFeatures(Eigen::Vector3d(3, 3, 0.1), scene)[1], -5.0);
}

TEST(FetchDomain, ControlsBeyondTheBoundsAreClippedAndNonFiniteOnesRejected) {
  const auto domain = MakeFetchDomain(kShort);
  auto ws = domain->MakeWorkspace();
  Eigen::VectorXd u = RandomControls(*domain, 3);
  u[4] = 1.0;
  u[20] = -1.0;
  Eigen::VectorXd beyond = u;
  beyond[4] = 7.0;
  beyond[20] = -1e300;
  Eigen::VectorXd a(3), b(3);
  domain->Features(*ws, kNoScenario, u, a);
  domain->Features(*ws, kNoScenario, beyond, b);
  EXPECT_TRUE(BitEqual(a, b));

  Eigen::VectorXd bad = u;
  bad[12] = std::nan("");
  try {
    domain->Features(*ws, kNoScenario, bad, a);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controls[12]"), std::string::npos) << e.what();
  }
  bad[12] = INFINITY;
  Eigen::MatrixXd ds(3, 0), dc(3, 35);
  EXPECT_THROW(domain->FeaturesAndJacobians(*ws, kNoScenario, bad, a, ds, dc),
               std::invalid_argument);
  EXPECT_THROW(domain->Rollout(*ws, kNoScenario, Eigen::VectorXd(34)), std::invalid_argument);
  EXPECT_THROW(domain->Rollout(*ws, Eigen::VectorXd(1), u), std::invalid_argument);
  // The workspace is still good.
  domain->Features(*ws, kNoScenario, u, b);
  EXPECT_TRUE(BitEqual(a, b));
}

TEST(FetchDomain, RolloutsAreBitForBitRepeatableAcrossWorkspacesAndThreads) {
  const auto domain = MakeFetchDomain(kShort);
  const Eigen::VectorXd u1 = RandomControls(*domain, 4), u2 = RandomControls(*domain, 5);
  auto serial = domain->MakeWorkspace();
  const Trajectory r1 = domain->Rollout(*serial, kNoScenario, u1);
  const Trajectory r2 = domain->Rollout(*serial, kNoScenario, u2);
  Trajectory t1, t2, again;
  auto ws1 = domain->MakeWorkspace(), ws2 = domain->MakeWorkspace();
  std::thread a([&] { t1 = domain->Rollout(*ws1, kNoScenario, u1); });
  std::thread b([&] {
    t2 = domain->Rollout(*ws2, kNoScenario, u2);
    again = domain->Rollout(*ws2, kNoScenario, u1);
  });
  a.join();
  b.join();
  EXPECT_TRUE(BitEqual(t1.states, r1.states));
  EXPECT_TRUE(BitEqual(t2.states, r2.states));
  EXPECT_TRUE(BitEqual(again.states, r1.states));
  EXPECT_TRUE(BitEqual(t1.features, r1.features));
  EXPECT_FALSE(BitEqual(r1.states, r2.states));
}

// Forward differences of Features() on full rollouts, with the same one-sided rule at the bounds.
Eigen::MatrixXd FullRolloutDifferences(const Domain& domain, DomainWorkspace& ws,
                                       const Eigen::VectorXd& u, double h, bool central) {
  Eigen::MatrixXd j(3, u.size());
  Eigen::VectorXd base(3), plus(3), minus(3);
  domain.Features(ws, kNoScenario, u, base);
  for (int i = 0; i < u.size(); ++i) {
    Eigen::VectorXd p = u, m = u;
    if (central) {
      p[i] += h;
      m[i] -= h;
      domain.Features(ws, kNoScenario, p, plus);
      domain.Features(ws, kNoScenario, m, minus);
      j.col(i) = (plus - minus) / (2 * h);
    } else {
      const double step = u[i] + h <= 1.0 ? h : -h;
      p[i] += step;
      domain.Features(ws, kNoScenario, p, plus);
      j.col(i) = (plus - base) / step;
    }
  }
  return j;
}

TEST(FetchDomain, ChunkRestartJacobianEqualsDifferencesOfFullRollouts) {
  // Same step and scheme: the only difference is restarting from the chunk snapshots and summing
  // the unchanged prefix once, so they agree to rounding (sums of ~30 features, divided by h).
  const auto domain = MakeFetchDomain({{"steps", 30}, {"chunks", 5}, {"fd_step", 1e-4}});
  auto ws = domain->MakeWorkspace();
  Eigen::VectorXd u = RandomControls(*domain, 6);
  u[8] = 1.0;  // at the bound: one-sided inward, in both computations
  Eigen::VectorXd phi(3);
  Eigen::MatrixXd ds(3, 0), dc(3, 35);
  domain->FeaturesAndJacobians(*ws, kNoScenario, u, phi, ds, dc);
  Eigen::VectorXd direct(3);
  domain->Features(*ws, kNoScenario, u, direct);
  EXPECT_TRUE(BitEqual(phi, direct));
  const Eigen::MatrixXd full = FullRolloutDifferences(*domain, *ws, u, 1e-4, false);
  EXPECT_LT((dc - full).cwiseAbs().maxCoeff(), 1e-8) << "restart\n" << dc << "\nfull\n" << full;
}

TEST(FetchDomain, JacobianAgreesWithIndependentCentralDifferences) {
  // Gentle controls keep the arm clear of joint limits and contacts, where the rollout is smooth.
  // The domain's default differences (forward, h = 1e-6) against central ones with h = 1e-4.
  const auto domain = MakeFetchDomain(kShort);
  auto ws = domain->MakeWorkspace();
  const Eigen::VectorXd u = RandomControls(*domain, 8, 0.3);
  Eigen::VectorXd phi(3);
  Eigen::MatrixXd ds(3, 0), dc(3, 35);
  domain->FeaturesAndJacobians(*ws, kNoScenario, u, phi, ds, dc);
  const Eigen::MatrixXd independent = FullRolloutDifferences(*domain, *ws, u, 1e-4, true);
  const double scale = independent.cwiseAbs().maxCoeff();
  ASSERT_GT(scale, 1e-3);
  EXPECT_LT((dc - independent).cwiseAbs().maxCoeff(), 1e-3 * scale) << "domain\n"
                                                                    << dc << "\nindependent\n"
                                                                    << independent;
  // Later chunks cannot change earlier states, so they move the features less; chunk 4 moves only
  // its own 6 of 31 states.
  EXPECT_GT(dc.leftCols(7).cwiseAbs().sum(), dc.rightCols(7).cwiseAbs().sum());
}

TEST(FetchDomain, JacobianThreadsGiveIdenticalResults) {
  const Eigen::VectorXd u = RandomControls(*MakeFetchDomain(kShort), 9);
  Eigen::MatrixXd reference;
  Eigen::VectorXd reference_phi;
  for (int threads : {1, 2, 3}) {
    const auto domain =
        MakeFetchDomain({{"steps", 30}, {"chunks", 5}, {"jacobian_threads", threads}});
    auto ws = domain->MakeWorkspace();
    Eigen::VectorXd phi(3);
    Eigen::MatrixXd ds(3, 0), dc(3, 35);
    domain->FeaturesAndJacobians(*ws, kNoScenario, u, phi, ds, dc);
    if (threads == 1) {
      reference = dc;
      reference_phi = phi;
    } else {
      EXPECT_TRUE(BitEqual(dc, reference)) << threads << " threads";
      EXPECT_TRUE(BitEqual(phi, reference_phi)) << threads << " threads";
    }
    // A second call on the same workspace gives the same again.
    Eigen::MatrixXd dc2(3, 35);
    domain->FeaturesAndJacobians(*ws, kNoScenario, u, phi, ds, dc2);
    EXPECT_TRUE(BitEqual(dc2, reference));
  }
}

TEST(FetchDomain, JacobianShapesAreChecked) {
  const auto domain = MakeFetchDomain(kShort);
  auto ws = domain->MakeWorkspace();
  const Eigen::VectorXd u = RandomControls(*domain, 10);
  Eigen::VectorXd phi(3);
  Eigen::MatrixXd ds(3, 0), wrong(3, 34), ds_wrong(3, 1), dc(3, 35);
  EXPECT_THROW(domain->FeaturesAndJacobians(*ws, kNoScenario, u, phi, ds, wrong),
               std::invalid_argument);
  EXPECT_THROW(domain->FeaturesAndJacobians(*ws, kNoScenario, u, phi, ds_wrong, dc),
               std::invalid_argument);
  const auto other = MakeFetchDomain(kShort);
  auto other_ws = other->MakeWorkspace();
  EXPECT_THROW(domain->Features(*other_ws, kNoScenario, u, phi), std::invalid_argument);
}

TEST(FetchDomain, ViewerJsonHasTheGripperPathAndTheSceneBoxes) {
  const auto domain = MakeFetchDomain({{"steps", 30}, {"chunks", 5}, {"scene", "test"}});
  auto ws = domain->MakeWorkspace();
  const Trajectory t = domain->Rollout(*ws, kNoScenario, RandomControls(*domain, 11));
  const nlohmann::json v = domain->ViewerJson(t);
  EXPECT_EQ(v.at("domain"), "fetch");
  EXPECT_EQ(v.at("scene"), "test");
  EXPECT_DOUBLE_EQ(v.at("dt").get<double>(), 0.01);
  ASSERT_EQ(v.at("gripper_path").size(), 31u);
  for (int k = 0; k < 3; ++k)
    EXPECT_EQ(v["gripper_path"][17][k].get<double>(), t.states(17, 7 + k));
  ASSERT_EQ(v.at("arm_joints").size(), 31u);
  EXPECT_EQ(v["arm_joints"][3][6].get<double>(), t.states(3, 6));
  EXPECT_EQ(v.at("joint_names")[0], "shoulder_pan_joint");
  ASSERT_EQ(v.at("boxes").size(), 3u);
  EXPECT_EQ(v["boxes"][1]["name"], "obstacle");
  EXPECT_EQ(v["boxes"][1]["center"], nlohmann::json::array({1.6, 0.4, 0.53}));
  EXPECT_EQ(v["boxes"][1]["half_size"], nlohmann::json::array({0.15, 0.2, 0.22}));
  EXPECT_EQ(v["boxes"][2]["center"], nlohmann::json::array({1.31, 1.06, 0.4}));
  EXPECT_EQ(v["boxes"][0]["half_size"], nlohmann::json::array({0.3, 0.706, 0.3}));
  Trajectory bad = t;
  bad.states = Eigen::MatrixXd(4, 8);
  EXPECT_THROW(domain->ViewerJson(bad), std::invalid_argument);
  bad = t;
  bad.domain = "lander";
  EXPECT_THROW(domain->ViewerJson(bad), std::invalid_argument);
}

TEST(FetchDomain, TestSceneStartsMirroredAndMeasuresItsOwnGoal) {
  const auto train = MakeFetchDomain(kShort);
  nlohmann::json options = kShort;
  options["scene"] = "test";
  const auto test = MakeFetchDomain(options);
  auto ws_train = train->MakeWorkspace(), ws_test = test->MakeWorkspace();
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(35);
  const Trajectory a = train->Rollout(*ws_train, kNoScenario, zero);
  const Trajectory b = test->Rollout(*ws_test, kNoScenario, zero);
  EXPECT_EQ(b.states(0, 0), -a.states(0, 0));
  for (int i = 1; i < 7; ++i) EXPECT_EQ(b.states(0, i), a.states(0, i));
  // Mirroring shoulder_pan swings the gripper to the other side of the base (y = 0.7441).
  EXPECT_GT(a.states(0, 8), 0.7441);
  EXPECT_LT(b.states(0, 8), 0.7441);
}

TEST(FetchDomain, ModelPathLoadsAUsersFileAndBadFilesAreClearErrors) {
  const ScopedTempFile file("fetch.xml", std::string(EmbeddedFetchModelXml()));
  const std::string& good = file.path();
  const auto from_file = MakeFetchDomain({{"steps", 30}, {"chunks", 5}, {"model_path", good}});
  const auto embedded = MakeFetchDomain(kShort);
  auto wf = from_file->MakeWorkspace(), we = embedded->MakeWorkspace();
  const Eigen::VectorXd u = RandomControls(*embedded, 12);
  EXPECT_TRUE(BitEqual(from_file->Rollout(*wf, kNoScenario, u).states,
                       embedded->Rollout(*we, kNoScenario, u).states));
  EXPECT_EQ(from_file->Options().at("model_path"), good);

  const auto error = [](const std::string& path) -> std::string {
    try {
      MakeFetchDomain({{"model_path", path}});
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_NE(error("/nonexistent/fetch.xml").find("/nonexistent/fetch.xml"), std::string::npos);
  const ScopedTempFile broken("broken.xml", "<mujoco><worldbody><body></mujoco>");
  EXPECT_NE(error(broken.path()).find(broken.path()), std::string::npos);
  const ScopedTempFile no_grip_file("no_grip.xml",
                                    "<mujoco><worldbody><body><joint name=\"x\"/><geom "
                                    "size=\"0.1\"/></body></worldbody></mujoco>");
  const std::string message = error(no_grip_file.path());
  EXPECT_NE(message.find(no_grip_file.path()), std::string::npos) << message;
  EXPECT_NE(message.find("shoulder_pan_joint"), std::string::npos) << message;
}

TEST(FetchDomain, UnstableUserModelIsARuntimeErrorAndTheProcessSurvives) {
  std::string xml(EmbeddedFetchModelXml());
  const std::string from = "<option timestep=\"0.0005\">";
  xml.replace(xml.find(from), from.size(), "<option timestep=\"0.0005\" gravity=\"0 0 -1e12\">");
  const ScopedTempFile file("unstable.xml", xml);
  const auto domain = MakeFetchDomain({{"steps", 10}, {"chunks", 5}, {"model_path", file.path()}});
  auto ws = domain->MakeWorkspace();
  Eigen::VectorXd phi(3);
  for (int attempt = 0; attempt < 2; ++attempt) {
    EXPECT_THROW(domain->Features(*ws, kNoScenario, Eigen::VectorXd::Zero(35), phi),
                 std::runtime_error);
  }
  Eigen::MatrixXd ds(3, 0), dc(3, 35);
  EXPECT_THROW(
      domain->FeaturesAndJacobians(*ws, kNoScenario, Eigen::VectorXd::Zero(35), phi, ds, dc),
      std::runtime_error);
}

TEST(FetchDomain, DefaultHorizonRollsOut151States) {
  const auto domain = MakeFetchDomain({});
  auto ws = domain->MakeWorkspace();
  const Trajectory t = domain->Rollout(*ws, kNoScenario, RandomControls(*domain, 13));
  EXPECT_EQ(t.states.rows(), 151);
  EXPECT_TRUE(t.features.allFinite());
  // The averaged features stay within the ranges their formulas allow.
  EXPECT_LT(t.features[0], 0.0);
  EXPECT_GE(t.features[0], -25.0);
  EXPECT_LT(t.features[1], 0.0);
  EXPECT_GE(t.features[1], -5.0);
  EXPECT_GT(t.features[2], 0.0);
  EXPECT_LT(t.features[2], 40.0);
}

}  // namespace
}  // namespace dempref
