#pragma once
// Shared helpers for the lander tests: gym's heuristic lander pilot, which lands on the pad and
// comes to rest, so tests can reach contact-rich states and Box2D's sleep.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "domains/lander/lander_world.hpp"

namespace dempref::lander_test {

// gym's heuristic(env, s) for the continuous lander: PD control of angle and hover height.
inline void GymHeuristic(const double* s, double* action) {
  const double angle_targ = std::clamp(s[0] * 0.5 + s[2] * 1.0, -0.4, 0.4);
  const double hover_targ = 0.55 * std::abs(s[0]);
  double angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0;
  double hover_todo = (hover_targ - s[1]) * 0.5 - s[3] * 0.5;
  if (s[6] != 0.0 || s[7] != 0.0) {
    angle_todo = 0.0;
    hover_todo = -s[3] * 0.5;
  }
  action[0] = std::clamp(hover_todo * 20 - 1, -1.0, 1.0);
  action[1] = std::clamp(-angle_todo * 20, -1.0, 1.0);
}

// The heuristic with a zero-order hold of steps/chunks steps, as piecewise-constant domain
// controls.
inline Eigen::VectorXd HeuristicChunkControls(const LanderScenario& scenario, int steps,
                                              int chunks) {
  const int hold = steps / chunks;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(2 * chunks);
  LanderWorld world(scenario);
  world.Step(0.0, 0.0);
  double obs[LanderWorld::kObservationSize];
  world.Observe(obs);
  for (int t = 0; t < steps; ++t) {
    const int c = t / hold;
    if (t % hold == 0) GymHeuristic(obs, &u[2 * c]);
    world.Step(u[2 * c], u[2 * c + 1]);
    world.Observe(obs);
    if (world.Termination() != LanderTermination::kRunning) break;
  }
  return u;
}

}  // namespace dempref::lander_test
