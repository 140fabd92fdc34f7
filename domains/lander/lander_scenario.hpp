#pragma once
// The fixed part of one Lunar Lander episode: the constants of gym 0.10.8's
// LunarLanderContinuous-v2 and what its seeded RNG draws at reset (terrain, initial force) and
// every step (engine dispersion). A scenario is a pure function of (seed, number of steps), so
// rollouts are deterministic in the controls.

#include <array>
#include <cstdint>
#include <vector>

namespace dempref {

// Constants of the environment, in Box2D world units unless named *Px (pixels, divided by kScale).
struct LanderConstants {
  static constexpr double kFps = 50.0;
  static constexpr double kScale = 30.0;
  static constexpr double kViewportW = 600.0;
  static constexpr double kViewportH = 400.0;
  static constexpr double kWorldW = kViewportW / kScale;  // W = 20
  static constexpr double kWorldH = kViewportH / kScale;  // H = 13.333
  static constexpr double kMainEnginePower = 13.0;
  static constexpr double kSideEnginePower = 0.6;
  static constexpr double kInitialRandom = 1000.0;
  static constexpr double kLegAwayPx = 20.0;
  static constexpr double kLegDownPx = 18.0;
  static constexpr double kLegWPx = 2.0;
  static constexpr double kLegHPx = 8.0;
  static constexpr double kLegSpringTorque = 40.0;
  static constexpr double kSideEngineHeightPx = 14.0;
  static constexpr double kSideEngineAwayPx = 12.0;
  static constexpr double kGravity = -10.0;
  static constexpr int kVelocityIterations = 180;
  static constexpr int kPositionIterations = 60;
  static constexpr int kTerrainChunks = 11;
  // gym's TimeLimit wrapper ends every episode after this many steps.
  static constexpr int kMaxEpisodeSteps = 1000;
  // Lander hull, counter-clockwise, in pixels.
  static constexpr std::array<std::array<double, 2>, 6> kLanderPolyPx = {
      {{-14, +17}, {-17, 0}, {-17, -10}, {+17, -10}, {+17, 0}, {+14, +17}}};
};

// Terrain, initial force and per-step dispersion of one seeded episode.
struct LanderScenario {
  std::uint64_t seed = 0;
  // The 12 heights as drawn, and after the helipad indices 3..7 were set to helipad_y.
  std::array<double, LanderConstants::kTerrainChunks + 1> drawn_heights{};
  std::array<double, LanderConstants::kTerrainChunks + 1> heights{};
  // Terrain polyline: (chunk_x[i], smooth_y[i]), i = 0..10.
  std::array<double, LanderConstants::kTerrainChunks> chunk_x{};
  std::array<double, LanderConstants::kTerrainChunks> smooth_y{};
  double helipad_x1 = 0.0;
  double helipad_x2 = 0.0;
  double helipad_y = 0.0;
  // Force applied to the lander's centre right after it is created (Newtons).
  double initial_force_x = 0.0;
  double initial_force_y = 0.0;
  // Engine dispersion, already divided by kScale: (d0, d1) for env step s at [2s], [2s+1];
  // step 0 is reset()'s zero-action step, so the sequence covers steps + 1 env steps.
  std::vector<double> dispersion;
};

// Draws the scenario of `seed` exactly as gym 0.10.8 does after env.seed(seed) and reset(), with
// dispersion for reset()'s step plus `steps` steps. Throws std::invalid_argument if steps < 0.
LanderScenario MakeLanderScenario(std::uint64_t seed, int steps);

}  // namespace dempref
