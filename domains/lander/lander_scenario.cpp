#include "domains/lander/lander_scenario.hpp"

#include <stdexcept>
#include <string>

#include "domains/lander/gym_seeding.hpp"

namespace dempref {

LanderScenario MakeLanderScenario(std::uint64_t seed, int steps) {
  if (steps < 0) {
    throw std::invalid_argument("MakeLanderScenario: steps must be >= 0 (got " +
                                std::to_string(steps) + ")");
  }
  using C = LanderConstants;
  constexpr int kChunks = C::kTerrainChunks;
  LanderScenario s;
  s.seed = seed;
  NumpyRandomState rng(GymSeedKey(seed));

  // Draw order matters: it is the order of gym's reset() and step().
  for (int i = 0; i <= kChunks; ++i) s.drawn_heights[i] = rng.Uniform(0.0, C::kWorldH / 2);
  for (int i = 0; i < kChunks; ++i) s.chunk_x[i] = C::kWorldW / (kChunks - 1) * i;
  s.helipad_x1 = s.chunk_x[kChunks / 2 - 1];
  s.helipad_x2 = s.chunk_x[kChunks / 2 + 1];
  s.helipad_y = C::kWorldH / 4;
  s.heights = s.drawn_heights;
  for (int i = kChunks / 2 - 2; i <= kChunks / 2 + 2; ++i) s.heights[i] = s.helipad_y;
  for (int i = 0; i < kChunks; ++i) {
    // Index -1 wraps to the last height, as Python's height[i-1] does.
    const double before = s.heights[i == 0 ? kChunks : i - 1];
    s.smooth_y[i] = 0.33 * (before + s.heights[i] + s.heights[i + 1]);
  }
  s.initial_force_x = rng.Uniform(-C::kInitialRandom, C::kInitialRandom);
  s.initial_force_y = rng.Uniform(-C::kInitialRandom, C::kInitialRandom);

  s.dispersion.resize(2 * (static_cast<std::size_t>(steps) + 1));
  for (double& d : s.dispersion) d = rng.Uniform(-1.0, 1.0) / C::kScale;
  return s;
}

}  // namespace dempref
