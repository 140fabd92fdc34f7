// Checksum64 does not depend on how the input is split, changes when any single bit of any word
// changes (also two sign bits at once), depends on the order, and keeps its value across builds.

#include "bus/checksum.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

namespace dempref::bus {
namespace {

std::vector<double> RandomValues(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::vector<double> values(n);
  for (auto& v : values) v = u(rng);
  return values;
}

void FlipBit(double* value, int bit) {
  uint64_t bits;
  std::memcpy(&bits, value, 8);
  bits ^= uint64_t{1} << bit;
  std::memcpy(value, &bits, 8);
}

TEST(Checksum64, IncrementalEqualsOneShotWhereverTheInputIsSplit) {
  const std::vector<double> values = RandomValues(103, 3);
  const uint64_t whole = HashDoubles(values.data(), values.size());
  for (std::size_t split : {0, 1, 2, 3, 5, 50, 102, 103}) {
    Checksum64 parts;
    parts.AddDoubles(values.data(), split);
    parts.AddDoubles(values.data() + split, values.size() - split);
    EXPECT_EQ(parts.value(), whole) << "split at " << split;
  }
  // Words one at a time (the integer path) give the same as the doubles' bit patterns.
  Checksum64 words;
  for (double v : values) {
    uint64_t bits;
    std::memcpy(&bits, &v, 8);
    words.AddUint64(bits);
  }
  EXPECT_EQ(words.value(), whole);
}

TEST(Checksum64, EveryFlippedBitChangesTheHash) {
  const std::vector<double> values = RandomValues(64, 7);
  const uint64_t clean = HashDoubles(values.data(), values.size());
  for (std::size_t position : {std::size_t{0}, std::size_t{1}, std::size_t{31}, std::size_t{63}}) {
    for (int bit = 0; bit < 64; ++bit) {
      std::vector<double> flipped = values;
      FlipBit(&flipped[position], bit);
      EXPECT_NE(HashDoubles(flipped.data(), flipped.size()), clean) << position << ":" << bit;
    }
  }
}

TEST(Checksum64, TwoFlippedTopBitsInOneLaneDoNotCancel) {
  // Words 0 and 4 share a lane; a plain multiply-xor hash loses a sign flip in both of them.
  const std::vector<double> values = RandomValues(16, 9);
  std::vector<double> negated = values;
  negated[0] = -negated[0];
  negated[4] = -negated[4];
  EXPECT_NE(HashDoubles(negated.data(), negated.size()), HashDoubles(values.data(), values.size()));
}

TEST(Checksum64, OrderAndLengthMatter) {
  const double ab[2] = {1.0, 2.0};
  const double ba[2] = {2.0, 1.0};
  EXPECT_NE(HashDoubles(ab, 2), HashDoubles(ba, 2));
  const double zeros[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
  EXPECT_NE(HashDoubles(zeros, 4), HashDoubles(zeros, 5));
  EXPECT_NE(HashDoubles(zeros, 0), HashDoubles(zeros, 4));
}

TEST(Checksum64, ValuesAreAProtocolConstant) {
  // Coordinators and workers of different builds must agree: these are the values this
  // definition gives; a change to the function must change the protocol on purpose.
  EXPECT_EQ(Checksum64().value(), 0x64588ec75a707d47ULL);
  const double values[5] = {1.5, -2.25, 0.0, 1e300, -0.0};
  EXPECT_EQ(HashDoubles(values, 5), 0x019cd3f2b6eef324ULL);
}

}  // namespace
}  // namespace dempref::bus
