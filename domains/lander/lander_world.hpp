#pragma once
// One Lunar Lander episode in its own Box2D world: gym 0.10.8's LunarLanderContinuous-v2 reset()
// and step() (without the decorative particles), driven by a LanderScenario. Not thread-safe; one
// per thread.

#include <box2d/box2d.h>

#include <array>
#include <memory>

#include "domains/lander/box2d_snapshot.hpp"
#include "domains/lander/lander_scenario.hpp"

namespace dempref {

// Why an episode ended (gym's done flag), checked in this order after every step.
enum class LanderTermination {
  kRunning,      // not done (or the horizon ran out first)
  kCrashed,      // the lander body touched the ground (gym's game_over)
  kOutOfBounds,  // |x| >= 1 in observation units
  kAsleep,       // Box2D put the lander to sleep: it came to rest
};

// Name for logs and JSON: "running", "crashed", "out_of_bounds", "asleep".
const char* LanderTerminationName(LanderTermination termination);

// Everything needed to continue an episode from a step boundary.
struct LanderWorldSnapshot {
  Box2dSnapshot box2d;
  int env_step = 0;
  bool game_over = false;
  std::array<bool, 2> leg_contact{};
};

// What one env step's action fires (gym's thresholds, after the float32 clip): the main engine at
// power 0.5..1 when main > 0, a side engine at 0.5..1 when |side| > 0.5. Step fires exactly this,
// and a viewer draws it.
struct LanderEngines {
  double main_power = 0.0;      // 0 = off
  double side_power = 0.0;      // 0 = off
  double side_direction = 0.0;  // +1 or -1 (the sign of the action) when the side engine fires
  static LanderEngines FromAction(double main_engine, double side_engine);
};

class LanderWorld {
 public:
  static constexpr int kObservationSize = 8;

  // Builds terrain, lander and legs and applies the initial force, as reset() does before its step.
  // `scenario` must outlive the world.
  explicit LanderWorld(const LanderScenario& scenario);
  ~LanderWorld();
  LanderWorld(const LanderWorld&) = delete;
  LanderWorld& operator=(const LanderWorld&) = delete;

  // One env step: clip the action to [-1, 1] (then to float32, as gym does), fire the engines with
  // this step's dispersion, world.Step(1/50, 180, 60). Env step 0 is reset()'s (0, 0) step. Throws
  // std::out_of_range when the scenario has no dispersion left for this step.
  void Step(double main_engine, double side_engine);

  // The 8-value observation (x, y, vx, vy, angle, angular velocity, leg contacts), rounded to
  // float32 like gym's.
  void Observe(double* observation) const;

  // gym's done flag for the current state, with the reason.
  LanderTermination Termination() const;

  // Env steps taken so far (reset()'s step included).
  int env_step() const { return env_step_; }

  void Capture(LanderWorldSnapshot* snapshot) const;
  // The snapshot must come from a LanderWorld of the same scenario.
  void Restore(const LanderWorldSnapshot& snapshot);

  const b2Body& lander() const { return *lander_; }
  const b2Body& leg(int i) const { return *legs_[i]; }

 private:
  class ContactListener : public b2ContactListener {
   public:
    explicit ContactListener(LanderWorld* owner) : owner_(owner) {}
    void BeginContact(b2Contact* contact) override;
    void EndContact(b2Contact* contact) override;

   private:
    LanderWorld* owner_;
  };

  const LanderScenario& scenario_;
  std::unique_ptr<b2World> world_;
  ContactListener listener_;
  b2Body* ground_ = nullptr;
  b2Body* lander_ = nullptr;
  std::array<b2Body*, 2> legs_{};  // legs_[0] is gym's legs[0] (i = -1, on the +x side)
  Box2dWorldLayout layout_;
  int env_step_ = 0;
  bool game_over_ = false;
  std::array<bool, 2> leg_contact_{};
};

}  // namespace dempref
