#pragma once
// A small, fully specified random generator (SplitMix64), so that a seed gives the same numbers on
// every platform and standard library: start k of a query is the same point on every worker.

#include <cstdint>

namespace dempref {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }

 private:
  std::uint64_t state_;
};

// A seed for stream `stream` derived from `seed` (different streams are independent).
inline std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t stream) {
  SplitMix64 a(seed ^ (0xD1B54A32D192ED03ULL * (stream + 1)));
  a.Next();
  return a.Next();
}

}  // namespace dempref
