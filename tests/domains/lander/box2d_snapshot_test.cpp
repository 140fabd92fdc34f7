#include "domains/lander/box2d_snapshot.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <memory>
#include <vector>

#include "domains/lander/lander_world.hpp"
#include "tests/domains/lander/lander_test_util.hpp"

namespace dempref {
namespace {

using Obs = std::array<double, LanderWorld::kObservationSize>;

// A heuristic landing (contacts, leg flags, sleep timers) with the world captured before every
// step.
struct Recording {
  std::vector<double> actions;  // 2 per step
  std::vector<LanderWorldSnapshot> before_step;
  std::vector<Obs> states;  // s0 .. s_n
};

Recording RecordLanding(const LanderScenario& scenario) {
  Recording r;
  LanderWorld world(scenario);
  world.Step(0.0, 0.0);
  r.states.emplace_back();
  world.Observe(r.states.back().data());
  for (int t = 0; t < 400; ++t) {
    r.before_step.emplace_back();
    world.Capture(&r.before_step.back());
    double a[2];
    lander_test::GymHeuristic(r.states.back().data(), a);
    r.actions.push_back(a[0]);
    r.actions.push_back(a[1]);
    world.Step(a[0], a[1]);
    r.states.emplace_back();
    world.Observe(r.states.back().data());
    if (world.Termination() != LanderTermination::kRunning) break;
  }
  return r;
}

// Runs `actions` from step t0 of a world already at that step; returns states s_{t0+1}.. to done.
std::vector<Obs> Continue(LanderWorld& world, const std::vector<double>& actions, int t0) {
  std::vector<Obs> out;
  const int n = static_cast<int>(actions.size() / 2);
  for (int t = t0; t < n; ++t) {
    world.Step(actions[2 * t], actions[2 * t + 1]);
    out.emplace_back();
    world.Observe(out.back().data());
    if (world.Termination() != LanderTermination::kRunning) break;
  }
  return out;
}

std::vector<Obs> FromScratch(const LanderScenario& scenario, const std::vector<double>& actions) {
  LanderWorld world(scenario);
  world.Step(0.0, 0.0);
  std::vector<Obs> out(1);
  world.Observe(out[0].data());
  const std::vector<Obs> rest = Continue(world, actions, 0);
  out.insert(out.end(), rest.begin(), rest.end());
  return out;
}

class LanderSnapshotTest : public ::testing::Test {
 protected:
  const LanderScenario scenario_ = MakeLanderScenario(77, 400);
  const Recording landing_ = RecordLanding(scenario_);
};

TEST_F(LanderSnapshotTest, TheLandingExercisesContactsAndSleep) {
  std::size_t most_contacts = 0;
  float most_sleep = 0.0f;
  for (const LanderWorldSnapshot& s : landing_.before_step) {
    most_contacts = std::max(most_contacts, s.box2d.contacts.size());
    for (const auto& b : s.box2d.bodies) most_sleep = std::max(most_sleep, b.sleep_time);
  }
  EXPECT_GE(most_contacts, 2u);
  EXPECT_GT(most_sleep, 0.3f);
  EXPECT_GT(landing_.actions.size() / 2, 150u);
}

TEST_F(LanderSnapshotTest, RestoredWorldContinuesBitForBit) {
  LanderWorld target(scenario_);  // built once, restored into again and again, like a Jacobian lane
  const int n = static_cast<int>(landing_.actions.size() / 2);
  for (int t = 0; t < n; t += 3) {
    target.Restore(landing_.before_step[t]);
    EXPECT_EQ(target.env_step(), t + 1);
    const std::vector<Obs> rest = Continue(target, landing_.actions, t);
    const std::vector<Obs> expected(landing_.states.begin() + t + 1, landing_.states.end());
    ASSERT_EQ(rest, expected) << "restored before step " << t;
    EXPECT_EQ(target.Termination(), LanderTermination::kAsleep);
  }
}

TEST_F(LanderSnapshotTest, PerturbedContinuationEqualsAPerturbedRolloutFromScratch) {
  LanderWorld target(scenario_);
  const int n = static_cast<int>(landing_.actions.size() / 2);
  for (int t = 0; t < n; t += 7) {
    std::vector<double> perturbed = landing_.actions;
    for (int k = t; k < n; ++k) {
      perturbed[2 * k] = std::clamp(perturbed[2 * k] + 0.3, -1.0, 1.0);
      perturbed[2 * k + 1] = -perturbed[2 * k + 1];
    }
    target.Restore(landing_.before_step[t]);
    std::vector<Obs> restarted(landing_.states.begin(), landing_.states.begin() + t + 1);
    const std::vector<Obs> rest = Continue(target, perturbed, t);
    restarted.insert(restarted.end(), rest.begin(), rest.end());
    ASSERT_EQ(restarted, FromScratch(scenario_, perturbed)) << "perturbed from step " << t;
  }
}

TEST_F(LanderSnapshotTest, JointImpulsesAndSleepTimersMatter) {
  // Controls for the snapshot's completeness: dropping what the public Box2D API cannot restore
  // changes the continuation, so the exact-equality tests above would notice a missing piece of
  // state.
  const int n = static_cast<int>(landing_.actions.size() / 2);
  const int t = n - 20;  // resting on the legs, sleep timer running
  LanderWorld target(scenario_);

  LanderWorldSnapshot no_warm_start = landing_.before_step[t];
  for (auto& j : no_warm_start.box2d.joints) j = Box2dSnapshot::RevoluteJoint{};
  target.Restore(no_warm_start);
  const std::vector<Obs> cold = Continue(target, landing_.actions, t);
  const std::vector<Obs> expected(landing_.states.begin() + t + 1, landing_.states.end());
  EXPECT_NE(cold, expected);

  // The recorded landing falls asleep at its last step; with the timers reset it is still awake
  // there.
  LanderWorldSnapshot awake_again = landing_.before_step[t];
  for (auto& b : awake_again.box2d.bodies) b.sleep_time = 0.0f;
  target.Restore(awake_again);
  Continue(target, landing_.actions, t);
  EXPECT_EQ(target.Termination(), LanderTermination::kRunning);
  target.Restore(landing_.before_step[t]);
  Continue(target, landing_.actions, t);
  EXPECT_EQ(target.Termination(), LanderTermination::kAsleep);
}

// A generic world: a chain of boxes on revolute joints dropped onto a pile of loose boxes.
struct Pile {
  std::unique_ptr<b2World> world = std::make_unique<b2World>(b2Vec2(0.0f, -10.0f));
  Pile() {
    b2BodyDef ground_def;
    b2Body* ground = world->CreateBody(&ground_def);
    b2EdgeShape edge;
    edge.SetTwoSided(b2Vec2(-20.0f, 0.0f), b2Vec2(20.0f, 0.0f));
    ground->CreateFixture(&edge, 0.0f);
    b2PolygonShape box;
    box.SetAsBox(0.5f, 0.5f);
    for (int i = 0; i < 12; ++i) {
      b2BodyDef def;
      def.type = b2_dynamicBody;
      def.position.Set(-3.0f + 0.55f * (i % 6), 0.5f + 1.05f * (i / 6));
      def.angle = 0.1f * i;
      world->CreateBody(&def)->CreateFixture(&box, 1.0f);
    }
    b2Body* previous = nullptr;
    for (int i = 0; i < 5; ++i) {
      b2BodyDef def;
      def.type = b2_dynamicBody;
      def.position.Set(-2.0f + 1.0f * i, 6.0f);
      b2Body* link = world->CreateBody(&def);
      b2PolygonShape bar;
      bar.SetAsBox(0.5f, 0.1f);
      link->CreateFixture(&bar, 2.0f);
      if (previous != nullptr) {
        b2RevoluteJointDef joint;
        joint.Initialize(previous, link, b2Vec2(-2.5f + 1.0f * i, 6.0f));
        joint.enableLimit = true;
        joint.lowerAngle = -0.5f;
        joint.upperAngle = 0.5f;
        world->CreateJoint(&joint);
      }
      previous = link;
    }
  }
  std::vector<float> Poses() const {
    std::vector<float> out;
    for (const b2Body* b = world->GetBodyList(); b != nullptr; b = b->GetNext()) {
      out.insert(out.end(), {b->GetPosition().x, b->GetPosition().y, b->GetAngle(),
                             b->GetLinearVelocity().x, b->GetAngularVelocity()});
    }
    return out;
  }
};

TEST(Box2dSnapshotTest, GenericWorldRestoresExactly) {
  Pile source;
  for (int i = 0; i < 40; ++i) source.world->Step(1.0f / 60, 8, 3);
  const Box2dWorldLayout source_layout = Box2dWorldLayout::Of(source.world.get());
  Box2dSnapshot snapshot;
  CaptureWorld(source_layout, &snapshot);
  ASSERT_GT(snapshot.contacts.size(), 5u);
  for (int i = 0; i < 120; ++i) source.world->Step(1.0f / 60, 8, 3);

  Pile target;  // fresh, never stepped
  RestoreWorld(snapshot, Box2dWorldLayout::Of(target.world.get()));
  for (int i = 0; i < 120; ++i) target.world->Step(1.0f / 60, 8, 3);
  EXPECT_EQ(target.Poses(), source.Poses());
  EXPECT_EQ(target.world->GetContactCount(), source.world->GetContactCount());
}

TEST(Box2dSnapshotTest, CaptureBeforeTheFirstStepIsRefused) {
  Pile pile;  // fixtures created, broad-phase moves pending
  Box2dSnapshot snapshot;
  EXPECT_THROW(CaptureWorld(Box2dWorldLayout::Of(pile.world.get()), &snapshot), std::logic_error);
}

TEST(Box2dSnapshotTest, RestoreIntoADifferentWorldIsRefused) {
  Pile pile;
  pile.world->Step(1.0f / 60, 8, 3);
  Box2dSnapshot snapshot;
  CaptureWorld(Box2dWorldLayout::Of(pile.world.get()), &snapshot);
  b2World other(b2Vec2(0.0f, -10.0f));
  b2BodyDef def;
  other.CreateBody(&def);
  EXPECT_THROW(RestoreWorld(snapshot, Box2dWorldLayout::Of(&other)), std::invalid_argument);
}

TEST(Box2dSnapshotTest, OnlyRevoluteJointsAreSupported) {
  b2World world(b2Vec2(0.0f, -10.0f));
  b2BodyDef def;
  def.type = b2_dynamicBody;
  b2Body* a = world.CreateBody(&def);
  b2Body* b = world.CreateBody(&def);
  b2WeldJointDef weld;
  weld.Initialize(a, b, b2Vec2(0.0f, 0.0f));
  world.CreateJoint(&weld);
  EXPECT_THROW(Box2dWorldLayout::Of(&world), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
