#include "bus/checksum.hpp"

#include <cstring>

namespace dempref::bus {
namespace {

constexpr uint64_t kK1 = 0x9e3779b97f4a7c15ULL;
constexpr uint64_t kK2 = 0xbf58476d1ce4e5b9ULL;
constexpr uint64_t kK3 = 0x94d049bb133111ebULL;

inline uint64_t Rotl(uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }

inline uint64_t Round(uint64_t lane, uint64_t word) { return Rotl(lane + word * kK1, 31) * kK2; }

// A bijective finaliser: every input bit affects every output bit.
inline uint64_t Avalanche(uint64_t z) {
  z = (z ^ (z >> 30)) * kK2;
  z = (z ^ (z >> 27)) * kK3;
  return z ^ (z >> 31);
}

inline uint64_t Bits(double value) {
  uint64_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  return bits;
}

}  // namespace

void Checksum64::AddUint64(uint64_t word) {
  uint64_t& lane = lanes_[words_ & 3U];
  lane = Round(lane, word);
  ++words_;
}

void Checksum64::AddDoubles(const double* values, std::size_t count) {
  std::size_t i = 0;
  for (; i < count && (words_ & 3U) != 0; ++i) AddUint64(Bits(values[i]));
  // Whole blocks of four: the lanes are independent, so the four rounds overlap in the pipeline.
  uint64_t a = lanes_[0], b = lanes_[1], c = lanes_[2], d = lanes_[3];
  for (; i + 4 <= count; i += 4) {
    a = Round(a, Bits(values[i]));
    b = Round(b, Bits(values[i + 1]));
    c = Round(c, Bits(values[i + 2]));
    d = Round(d, Bits(values[i + 3]));
    words_ += 4;
  }
  lanes_[0] = a;
  lanes_[1] = b;
  lanes_[2] = c;
  lanes_[3] = d;
  for (; i < count; ++i) AddUint64(Bits(values[i]));
}

uint64_t Checksum64::value() const {
  uint64_t h = words_ * kK3;
  for (uint64_t lane : lanes_) h = Rotl(h ^ Avalanche(lane), 27) * kK1 + kK2;
  return Avalanche(h);
}

uint64_t HashDoubles(const double* values, std::size_t count) {
  Checksum64 hash;
  hash.AddDoubles(values, count);
  return hash.value();
}

}  // namespace dempref::bus
