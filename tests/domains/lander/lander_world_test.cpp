#include "domains/lander/lander_world.hpp"

#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "tests/domains/lander/lander_test_util.hpp"

namespace dempref {
namespace {

using C = LanderConstants;
using Obs = std::array<double, LanderWorld::kObservationSize>;

struct Episode {
  std::vector<Obs> states;  // s0 (after reset's step) .. s_k
  LanderTermination termination = LanderTermination::kRunning;
};

// Constant action (a0, a1) for up to `steps` steps after reset, stopping at done.
Episode RunConstant(const LanderScenario& scenario, double a0, double a1, int steps) {
  Episode e;
  LanderWorld world(scenario);
  world.Step(0.0, 0.0);
  e.states.emplace_back();
  world.Observe(e.states.back().data());
  for (int t = 0; t < steps; ++t) {
    world.Step(a0, a1);
    e.states.emplace_back();
    world.Observe(e.states.back().data());
    e.termination = world.Termination();
    if (e.termination != LanderTermination::kRunning) break;
  }
  return e;
}

double WorldX(const Obs& s) { return s[0] * (C::kWorldW / 2) + C::kWorldW / 2; }

class LanderWorldTest : public ::testing::Test {
 protected:
  const LanderScenario scenario_ = MakeLanderScenario(77, 400);
};

TEST_F(LanderWorldTest, InitialObservationMatchesTheReferenceDemos) {
  // Facts: the reference's stored demos start at (0.0076, 1.4000, 0.7744, -0.4857, -0.0089,
  // -0.1754, 0, 0) (4 decimals). Position and velocity agree to that precision; angle and angular
  // velocity come out -0.0088 and -0.1752: the legs start outside their joint limits, and Box2D 2.4
  // solves revolute limits differently from the 2.3 in pybox2d, hence a 2e-4 difference there.
  LanderWorld world(scenario_);
  world.Step(0.0, 0.0);
  Obs s{};
  world.Observe(s.data());
  const Obs reference = {0.0076, 1.4000, 0.7744, -0.4857, -0.0089, -0.1754, 0.0, 0.0};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(s[i], reference[i], 5e-5 + 1e-6) << "observation " << i;
  EXPECT_NEAR(s[4], reference[4], 2e-4);
  EXPECT_NEAR(s[5], reference[5], 4e-4);
  EXPECT_EQ(s[6], 0.0);
  EXPECT_EQ(s[7], 0.0);
  EXPECT_EQ(world.Termination(), LanderTermination::kRunning);
  EXPECT_EQ(world.env_step(), 1);
}

TEST_F(LanderWorldTest, ObservationsAreFloat32LikeGyms) {
  LanderWorld world(scenario_);
  world.Step(0.0, 0.0);
  Obs s{};
  world.Observe(s.data());
  for (double v : s) EXPECT_EQ(v, static_cast<double>(static_cast<float>(v)));
}

TEST_F(LanderWorldTest, FreeFallCrashesOffThePad) {
  // Zero controls: the initial push (957, -854) N carries the lander right while it falls 9 m; it
  // hits the terrain right of the pad (x ~ 14.6 > helipad_x2 = 12) body first, so game_over ends
  // the episode after 58 steps (59 stored states, like the reference demos' 56-59).
  const Episode e = RunConstant(scenario_, 0.0, 0.0, 150);
  EXPECT_EQ(e.termination, LanderTermination::kCrashed);
  ASSERT_EQ(e.states.size(), 59u);
  const Obs& last = e.states.back();
  EXPECT_GT(WorldX(last), scenario_.helipad_x2);
  EXPECT_LT(last[1], 0.0);   // below the pad's leg height: down on the terrain
  EXPECT_LT(last[3], -0.3);  // still falling fast: a crash, not a landing
  for (std::size_t i = 1; i < e.states.size(); ++i)
    EXPECT_LT(e.states[i][1], e.states[i - 1][1]) << i;
}

TEST_F(LanderWorldTest, FullMainEngineClimbs) {
  // Thrust 13 * 4/30 per step against gravity on ~4.96 kg: net ~ +7.5 m/s^2 up, so after the
  // initial downward 3.6 m/s is cancelled (~25 steps) the lander climbs until it drifts out of
  // bounds.
  const Episode e = RunConstant(scenario_, 1.0, 0.0, 150);
  EXPECT_NE(e.termination, LanderTermination::kCrashed);
  ASSERT_GT(e.states.size(), 60u);
  for (std::size_t i = 40; i < e.states.size(); ++i) {
    EXPECT_GT(e.states[i][3], 0.0) << i;
    EXPECT_GT(e.states[i][1], e.states[i - 1][1]) << i;
  }
  EXPECT_GT(e.states.back()[1], e.states.front()[1]);
  // Without the engine the same steps fall: the engine, not the initial push, makes the climb.
  const Episode off = RunConstant(scenario_, 0.0, 0.0, 30);
  EXPECT_LT(off.states[30][3], e.states[30][3]);
}

TEST_F(LanderWorldTest, SideEngineTurnsTheWayTheFactsSay) {
  // a1 > 0.5 (direction +1) fires at (-12/30 sideways, +14/30 up) from the centre and pushes toward
  // +x (impulse -ox * 0.6 with ox = side.x * 12/30 < 0): clockwise torque, angle decreases, vx
  // increases.
  const Episode none = RunConstant(scenario_, 0.0, 0.0, 20);
  const Episode plus = RunConstant(scenario_, 0.0, 1.0, 20);
  const Episode minus = RunConstant(scenario_, 0.0, -1.0, 20);
  for (int t = 1; t <= 20; ++t) {
    EXPECT_LT(plus.states[t][5], none.states[t][5]) << t;  // angular velocity
    EXPECT_GT(minus.states[t][5], none.states[t][5]) << t;
    EXPECT_LT(plus.states[t][4], none.states[t][4]) << t;  // angle
    EXPECT_GT(minus.states[t][4], none.states[t][4]) << t;
    EXPECT_GT(plus.states[t][2], none.states[t][2]) << t;  // vx
    EXPECT_LT(minus.states[t][2], none.states[t][2]) << t;
  }
  EXPECT_LT(plus.states[20][5], 0.0);
  EXPECT_GT(minus.states[20][5], 0.0);
}

TEST_F(LanderWorldTest, EnginesFireOnlyAboveTheirThresholds) {
  const Episode none = RunConstant(scenario_, 0.0, 0.0, 40);
  // a0 <= 0 and |a1| <= 0.5 do nothing at all: bit-identical to zero controls.
  for (const auto& [a0, a1] :
       std::vector<std::pair<double, double>>{{-0.7, 0.5}, {-1.0, -0.5}, {0.0, 0.3}}) {
    const Episode idle = RunConstant(scenario_, a0, a1, 40);
    EXPECT_EQ(idle.states, none.states) << a0 << ", " << a1;
  }
  // Just above 0 the main engine jumps to half power; just above 0.5 the side engine fires.
  EXPECT_NE(RunConstant(scenario_, 1e-6, 0.0, 40).states, none.states);
  EXPECT_NE(RunConstant(scenario_, 0.0, 0.500001, 40).states, none.states);
}

TEST_F(LanderWorldTest, ActionsAreClippedToTheBox) {
  EXPECT_EQ(RunConstant(scenario_, 5.0, -3.0, 30).states,
            RunConstant(scenario_, 1.0, -1.0, 30).states);
}

TEST_F(LanderWorldTest, HeuristicPilotLandsOnThePadAndFallsAsleep) {
  LanderWorld world(scenario_);
  world.Step(0.0, 0.0);
  Obs s{};
  world.Observe(s.data());
  LanderTermination termination = LanderTermination::kRunning;
  int steps = 0;
  bool both_legs = false;
  while (termination == LanderTermination::kRunning && steps < 400) {
    double a[2];
    lander_test::GymHeuristic(s.data(), a);
    world.Step(a[0], a[1]);
    world.Observe(s.data());
    termination = world.Termination();
    both_legs = both_legs || (s[6] == 1.0 && s[7] == 1.0);
    ++steps;
  }
  EXPECT_EQ(termination, LanderTermination::kAsleep);
  EXPECT_TRUE(both_legs);
  EXPECT_EQ(s[6], 1.0);
  EXPECT_EQ(s[7], 1.0);
  EXPECT_GT(WorldX(s), scenario_.helipad_x1);
  EXPECT_LT(WorldX(s), scenario_.helipad_x2);
  EXPECT_FALSE(world.lander().IsAwake());
}

TEST_F(LanderWorldTest, StepBeyondTheScenarioHorizonThrows) {
  const LanderScenario short_scenario = MakeLanderScenario(77, 2);
  LanderWorld world(short_scenario);
  world.Step(0.0, 0.0);
  world.Step(0.0, 0.0);
  world.Step(0.0, 0.0);
  EXPECT_THROW(world.Step(0.0, 0.0), std::out_of_range);
}

TEST(LanderTerminationTest, Names) {
  EXPECT_STREQ(LanderTerminationName(LanderTermination::kRunning), "running");
  EXPECT_STREQ(LanderTerminationName(LanderTermination::kCrashed), "crashed");
  EXPECT_STREQ(LanderTerminationName(LanderTermination::kOutOfBounds), "out_of_bounds");
  EXPECT_STREQ(LanderTerminationName(LanderTermination::kAsleep), "asleep");
}

}  // namespace
}  // namespace dempref
