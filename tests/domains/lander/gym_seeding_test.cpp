#include "domains/lander/gym_seeding.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>

namespace dempref {
namespace {

std::string Hex(const std::array<std::uint8_t, 64>& digest) {
  std::string out;
  char byte[3];
  for (std::uint8_t b : digest) {
    std::snprintf(byte, sizeof(byte), "%02x", b);
    out += byte;
  }
  return out;
}

TEST(Sha512Test, MatchesFipsExamples) {
  EXPECT_EQ(Hex(Sha512("abc")),
            "ddaf35a193617abacc417349ae20413112e6fa4e89a97ea20a9eeee64b55d39a"
            "2192992a274fc1a836ba3c23a3feebbd454d4423643ce80e2a9ac94fa54ca49f");
  EXPECT_EQ(Hex(Sha512("")),
            "cf83e1357eefb8bdf1542850d66d8007d620e4050b5715dc83f4a921d36ce9ce"
            "47d0d13c5d85f2b0ff8318d2877eec2f63b931bd47417a81a538327af927da3e");
  EXPECT_EQ(
      Hex(Sha512("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopq"
                 "klmnopqrlmnopqrsmnopqrstnopqrstu")),
      "8e959b75dae313da8cf4f72814fc143f8f7779c6eb9f7fa17299aeadb6889018"
      "501d289e4900f7e4331b99dec4b5433ac7d329eeb6dd26545e96e55b874be909");
}

TEST(Sha512Test, PaddingAtBlockBoundaries) {
  // Lengths 111, 112 and 128 put the length field at the end of a block or force one more block
  // (expected digests from coreutils' sha512sum).
  EXPECT_EQ(Hex(Sha512(std::string(111, '0'))),
            "9e14b633e0befc8d09837c9f460f0680f8f7057f5dc4175b1ee18a6e379f8c92"
            "12cdde5585eaf29a598fb082ff733d6ea6d34c80e9e04e0a8c0bb0416065399d");
  EXPECT_EQ(Hex(Sha512(std::string(112, '0'))),
            "92ceff8ce05164a1d75c984e53dc29e4cff9cfe5a51207f6ea03ac37b39bccac"
            "ad3513f0673a237d233019f71913a4932821b63420e976022753d7179d3bc7c1");
  EXPECT_EQ(Hex(Sha512(std::string(128, '0'))),
            "7a4d4946a50ee10e8cdce556a00f21757a2023d39a895c780996e77d6c27f8c3"
            "1ebe1bb307516be895b5d006957e0a1ed495ca6c37d8a74913694406d5f2c26e");
}

TEST(GymSeedKeyTest, SeventySevenGivesTheReferenceKey) {
  // Reference facts §3: gym's np_random(77) seeds RandomState with init_by_array [2270856836,
  // 2852140377].
  EXPECT_EQ(GymSeedKey(77), (std::vector<std::uint32_t>{2270856836u, 2852140377u}));
}

TEST(GymSeedKeyTest, DifferentSeedsGiveDifferentKeys) {
  EXPECT_NE(GymSeedKey(0), GymSeedKey(1));
  EXPECT_NE(GymSeedKey(77), GymSeedKey(78));
  EXPECT_FALSE(GymSeedKey(12345).empty());
}

TEST(NumpyRandomStateTest, IntegerSeedingMatchesStdMt19937) {
  // init_genrand is the seeding std::mt19937 specifies, so the raw streams must agree exactly.
  for (std::uint32_t seed : {5489u, 0u, 77u, 4294967295u}) {
    NumpyRandomState ours = NumpyRandomState::FromInteger(seed);
    std::mt19937 reference(seed);
    for (int i = 0; i < 2000; ++i)
      ASSERT_EQ(ours.NextUint32(), reference()) << "seed " << seed << " draw " << i;
  }
}

TEST(NumpyRandomStateTest, RandomSampleIsIn01AndUniformScales) {
  NumpyRandomState rng(GymSeedKey(5));
  double sum = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const double r = rng.RandomSample();
    ASSERT_GE(r, 0.0);
    ASSERT_LT(r, 1.0);
    sum += r;
  }
  EXPECT_NEAR(sum / 20000, 0.5, 0.01);
  NumpyRandomState a(GymSeedKey(9));
  NumpyRandomState b(GymSeedKey(9));
  EXPECT_DOUBLE_EQ(a.Uniform(-3.0, 5.0), -3.0 + 8.0 * b.RandomSample());
}

TEST(NumpyRandomStateTest, EmptyKeyIsRejected) {
  EXPECT_THROW(NumpyRandomState(std::vector<std::uint32_t>{}), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
