#pragma once
// The random stream of the reference's Lunar Lander: gym 0.10.8 turns an integer seed into a NumPy
// RandomState (MT19937) key by SHA-512, and the environment draws NumPy's 53-bit uniforms from it.
// Reproducing the stream makes every seed the same scenario (terrain, initial force, dispersion) as
// gym's LunarLanderContinuous-v2 after env.seed(seed); seed 77 is the one all reference experiments
// use.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace dempref {

// SHA-512 digest (FIPS 180-4) of `message`.
std::array<std::uint8_t, 64> Sha512(const std::string& message);

// gym.utils.seeding: the MT19937 init_by_array key for an integer seed (little-endian 32-bit words
// of the first 8 digest bytes of SHA-512(decimal seed), high zero words dropped). 77 ->
// {2270856836, 2852140377}.
std::vector<std::uint32_t> GymSeedKey(std::uint64_t seed);

// MT19937 with the reference seeding routines, and NumPy's legacy RandomState doubles on top.
class NumpyRandomState {
 public:
  // Seeded with init_by_array(key), as RandomState.seed(list) does.
  explicit NumpyRandomState(const std::vector<std::uint32_t>& key);

  // Seeded with init_genrand(seed) (RandomState.seed(int); std::mt19937's own seeding).
  static NumpyRandomState FromInteger(std::uint32_t seed);

  // Next raw 32-bit output.
  std::uint32_t NextUint32();
  // random_sample(): 53-bit double in [0, 1) from two outputs.
  double RandomSample();
  // uniform(low, high) = low + (high - low) * random_sample().
  double Uniform(double low, double high);

 private:
  NumpyRandomState() = default;
  void InitGenrand(std::uint32_t seed);
  void Twist();

  static constexpr int kN = 624;
  std::array<std::uint32_t, kN> mt_{};
  int index_ = kN;
};

}  // namespace dempref
