// FNV-1a 64 matches the published test vectors, is independent of how the input is split, and
// changes when any single bit of a double changes.

#include "bus/checksum.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

namespace dempref::bus {
namespace {

TEST(Fnv1a64, MatchesReferenceVectors) {
  // Test vectors of the FNV reference (Fowler, Noll, Vo): "", "a", "foobar".
  EXPECT_EQ(Fnv1a64().value(), 0xcbf29ce484222325ULL);
  Fnv1a64 a;
  a.AddBytes("a", 1);
  EXPECT_EQ(a.value(), 0xaf63dc4c8601ec8cULL);
  Fnv1a64 foobar;
  foobar.AddBytes("foobar", 6);
  EXPECT_EQ(foobar.value(), 0x85944171f73967e8ULL);
}

TEST(Fnv1a64, IncrementalEqualsOneShot) {
  Fnv1a64 whole;
  whole.AddBytes("foobar", 6);
  Fnv1a64 parts;
  parts.AddBytes("foo", 3);
  parts.AddBytes("bar", 3);
  EXPECT_EQ(whole.value(), parts.value());
}

TEST(Fnv1a64, DoublesAreHashedAsLittleEndianBytes) {
  const double values[2] = {1.5, -2.25};
  unsigned char bytes[16];
  for (int k = 0; k < 2; ++k) {
    uint64_t bits;
    std::memcpy(&bits, &values[k], 8);
    for (int i = 0; i < 8; ++i) bytes[8 * k + i] = static_cast<unsigned char>(bits >> (8 * i));
  }
  Fnv1a64 by_bytes;
  by_bytes.AddBytes(bytes, sizeof bytes);
  EXPECT_EQ(HashDoubles(values, 2), by_bytes.value());
}

TEST(Fnv1a64, EveryFlippedBitChangesTheHash) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::vector<double> values(64);
  for (auto& v : values) v = u(rng);
  const uint64_t clean = HashDoubles(values.data(), values.size());
  for (std::size_t position : {std::size_t{0}, std::size_t{31}, std::size_t{63}}) {
    for (int bit = 0; bit < 64; ++bit) {
      std::vector<double> flipped = values;
      uint64_t bits;
      std::memcpy(&bits, &flipped[position], 8);
      bits ^= uint64_t{1} << bit;
      std::memcpy(&flipped[position], &bits, 8);
      EXPECT_NE(HashDoubles(flipped.data(), flipped.size()), clean) << position << ":" << bit;
    }
  }
}

TEST(Fnv1a64, OrderMatters) {
  const double ab[2] = {1.0, 2.0};
  const double ba[2] = {2.0, 1.0};
  EXPECT_NE(HashDoubles(ab, 2), HashDoubles(ba, 2));
}

}  // namespace
}  // namespace dempref::bus
