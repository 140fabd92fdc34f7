#include "domains/lander/lander_scenario.hpp"

#include <gtest/gtest.h>

namespace dempref {
namespace {

using C = LanderConstants;

TEST(LanderScenarioTest, SeedSeventySevenHasTheReferenceTerrainAndForce) {
  // Lunar lander facts, "Randomness in the reference experiments" (printed to 6 decimals / 3 for
  // force).
  const double kHeights[12] = {1.945772, 0.209874, 5.249039, 1.029111, 6.072192, 2.105154,
                               1.39955,  3.103145, 0.005957, 1.445132, 0.125487, 0.830213};
  const LanderScenario s = MakeLanderScenario(77, 150);
  for (int i = 0; i < 12; ++i) EXPECT_NEAR(s.drawn_heights[i], kHeights[i], 1e-6) << "height " << i;
  EXPECT_NEAR(s.initial_force_x, 957.725, 1e-3);
  EXPECT_NEAR(s.initial_force_y, -853.581, 1e-3);
}

TEST(LanderScenarioTest, TerrainFollowsTheResetRecipe) {
  const LanderScenario s = MakeLanderScenario(77, 150);
  EXPECT_DOUBLE_EQ(s.helipad_y, C::kWorldH / 4);
  EXPECT_DOUBLE_EQ(s.helipad_x1, 8.0);
  EXPECT_DOUBLE_EQ(s.helipad_x2, 12.0);
  for (int i = 0; i < 11; ++i) EXPECT_DOUBLE_EQ(s.chunk_x[i], 2.0 * i);
  for (int i = 0; i < 12; ++i) {
    if (i >= 3 && i <= 7) {
      EXPECT_EQ(s.heights[i], s.helipad_y) << i;
    } else {
      EXPECT_EQ(s.heights[i], s.drawn_heights[i]) << i;
    }
  }
  // smooth_y[0] wraps to the last height; the pad is flat at 0.99 * H/4 (0.33, not 1/3).
  EXPECT_DOUBLE_EQ(s.smooth_y[0], 0.33 * (s.heights[11] + s.heights[0] + s.heights[1]));
  EXPECT_DOUBLE_EQ(s.smooth_y[5], 0.33 * (3 * s.helipad_y));
  EXPECT_DOUBLE_EQ(s.smooth_y[4], s.smooth_y[6]);
  EXPECT_DOUBLE_EQ(s.smooth_y[10], 0.33 * (s.heights[9] + s.heights[10] + s.heights[11]));
}

TEST(LanderScenarioTest, DispersionCoversResetStepAndHorizon) {
  const LanderScenario s = MakeLanderScenario(77, 150);
  ASSERT_EQ(s.dispersion.size(), 2u * 151u);
  for (double d : s.dispersion) {
    EXPECT_GE(d, -1.0 / C::kScale);
    EXPECT_LT(d, 1.0 / C::kScale);
  }
  // A longer horizon extends the same stream: the first draws do not depend on the horizon.
  const LanderScenario longer = MakeLanderScenario(77, 300);
  for (std::size_t i = 0; i < s.dispersion.size(); ++i)
    ASSERT_EQ(s.dispersion[i], longer.dispersion[i]);
}

TEST(LanderScenarioTest, DeterministicPerSeedAndDifferentAcrossSeeds) {
  const LanderScenario a = MakeLanderScenario(3, 20);
  const LanderScenario b = MakeLanderScenario(3, 20);
  const LanderScenario c = MakeLanderScenario(4, 20);
  EXPECT_EQ(a.drawn_heights, b.drawn_heights);
  EXPECT_EQ(a.dispersion, b.dispersion);
  EXPECT_EQ(a.initial_force_x, b.initial_force_x);
  EXPECT_NE(a.drawn_heights, c.drawn_heights);
  EXPECT_NE(a.initial_force_x, c.initial_force_x);
}

TEST(LanderScenarioTest, NegativeStepsAreRejected) {
  EXPECT_THROW(MakeLanderScenario(77, -1), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
