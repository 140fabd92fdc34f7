// The sample-set checksum is XXH3-64 of the values' bit patterns: it changes when any single bit
// of any value changes (also two sign bits at once), depends on the order, the length and the
// seed, and keeps its value across builds.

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

uint64_t Bits(double value) {
  uint64_t bits;
  std::memcpy(&bits, &value, 8);
  return bits;
}

void FlipBit(double* value, int bit) {
  const uint64_t bits = Bits(*value) ^ (uint64_t{1} << bit);
  std::memcpy(value, &bits, 8);
}

TEST(Checksum, IsXxh3OfTheBitPatterns) {
  // XXH3-64 of no input with seed 0, as the xxHash specification gives it.
  EXPECT_EQ(HashDoubles(nullptr, 0), 0x2d06800538d394c2ULL);
  EXPECT_EQ(HashWords(nullptr, 0), 0x2d06800538d394c2ULL);
  // A double and its bit pattern as a word hash alike.
  const std::vector<double> values = RandomValues(103, 3);
  std::vector<uint64_t> words;
  for (double v : values) words.push_back(Bits(v));
  EXPECT_EQ(HashDoubles(values.data(), values.size()), HashWords(words.data(), words.size()));
  EXPECT_EQ(HashDoubles(values.data(), values.size(), 42),
            HashWords(words.data(), words.size(), 42));
}

TEST(Checksum, EveryFlippedBitChangesTheHash) {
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

TEST(Checksum, TwoFlippedSignBitsDoNotCancel) {
  // Words 0 and 4 shared a lane of the previous hash; a plain multiply-xor hash loses a sign flip
  // in both of them.
  const std::vector<double> values = RandomValues(16, 9);
  std::vector<double> negated = values;
  negated[0] = -negated[0];
  negated[4] = -negated[4];
  EXPECT_NE(HashDoubles(negated.data(), negated.size()), HashDoubles(values.data(), values.size()));
}

TEST(Checksum, OrderLengthAndSeedMatter) {
  const double ab[2] = {1.0, 2.0};
  const double ba[2] = {2.0, 1.0};
  EXPECT_NE(HashDoubles(ab, 2), HashDoubles(ba, 2));
  const double zeros[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
  EXPECT_NE(HashDoubles(zeros, 4), HashDoubles(zeros, 5));
  EXPECT_NE(HashDoubles(zeros, 0), HashDoubles(zeros, 4));
  EXPECT_NE(HashDoubles(ab, 2, 1), HashDoubles(ab, 2, 2));
}

TEST(Checksum, ValuesAreAProtocolConstant) {
  // Coordinators and workers of different builds must agree: these are the values this
  // definition gives; a change to the function must change the protocol on purpose.
  const double values[5] = {1.5, -2.25, 0.0, 1e300, -0.0};
  EXPECT_EQ(HashDoubles(values, 5), 0x9a2d44d0852b7c5fULL);
  const uint64_t words[3] = {1, 2, 0xffffffffffffffffULL};
  EXPECT_EQ(HashWords(words, 3, 7), 0x63426c12772c6971ULL);
}

}  // namespace
}  // namespace dempref::bus
