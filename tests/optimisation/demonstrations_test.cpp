#include "optimisation/demonstrations.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace dempref {
namespace {

const Eigen::Vector4d kDriverWeight = Eigen::Vector4d(0.5, -0.2, 0.2, -0.7).normalized();

// The 5-step MPC is myopic: it need not beat every control sequence, but it must beat doing nothing
// and typical random driving.
TEST(Demonstrations, DriverMpcBeatsZeroAndTypicalRandomControls) {
  DriverDomain demo(DriverOptions::Demonstration());
  const Trajectory d = DriverMpcDemonstration(demo, kDriverWeight);
  ASSERT_EQ(d.states.rows(), 50);
  ASSERT_EQ(d.controls.size(), 100);
  auto ws = demo.MakeWorkspace();
  Eigen::VectorXd phi(4);
  demo.Features(*ws, demo.DefaultScenario(), Eigen::VectorXd::Zero(100), phi);
  EXPECT_GT(kDriverWeight.dot(d.features), kDriverWeight.dot(phi));
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> random_rewards;
  for (int trial = 0; trial < 21; ++trial) {
    Eigen::VectorXd c(100);
    for (auto& v : c) v = u(rng);
    demo.Features(*ws, demo.DefaultScenario(), c, phi);
    random_rewards.push_back(kDriverWeight.dot(phi));
  }
  std::nth_element(random_rewards.begin(), random_rewards.begin() + 10, random_rewards.end());
  EXPECT_GT(kDriverWeight.dot(d.features), random_rewards[10]);
  // It stays on the road and avoids the other car (which sits in the right lane).
  EXPECT_GT(d.features[0], 25.0);   // mostly near a lane centre
  EXPECT_GT(d.features[3], -45.0);  // collision feature is -50 when far away all the time, 0 on top
  EXPECT_TRUE(((d.controls.array() >= -1.0) && (d.controls.array() <= 1.0)).all());
}

TEST(Demonstrations, MpcIsDeterministic) {
  DriverDomain demo(DriverOptions::Demonstration());
  EXPECT_EQ(DriverMpcDemonstration(demo, kDriverWeight).controls,
            DriverMpcDemonstration(demo, kDriverWeight).controls);
}

TEST(Demonstrations, MultiStartDemonstrationMaximisesTheReward) {
  DriverDomain domain(DriverOptions{});
  DemonstrationOptions options;
  options.num_starts = 4;
  const Trajectory d = OptimizedDemonstration(domain, kDriverWeight, options);
  auto ws = domain.MakeWorkspace();
  Eigen::VectorXd phi(4);
  domain.Features(*ws, domain.DefaultScenario(), Eigen::VectorXd::Zero(20), phi);
  EXPECT_GT(kDriverWeight.dot(d.features), kDriverWeight.dot(phi));
  EXPECT_THROW(OptimizedDemonstration(domain, Eigen::Vector3d(1, 0, 0), options),
               std::invalid_argument);
}

}  // namespace
}  // namespace dempref
