#pragma once
// exp and log over arrays for the query objective's inner loops. Plain arithmetic and bit
// operations with no branches, so the compiler turns the loops into SIMD code even with SSE2 only
// (libm's calls are not vectorised, and Eigen's SSE2 exp emulates a floor). Accurate to a few ulp
// on the stated ranges.

#include <Eigen/Core>
#include <cstdint>
#include <cstring>

namespace dempref {
namespace vector_math {

// x[i] = exp(x[i]) for |x[i]| <= 700 (relative error below 1e-15). Outside that range: garbage.
[[gnu::always_inline]] inline void ExpInPlace(double* x, Eigen::Index count) {
  constexpr double kShifter = 0x1.8p52;  // adding it rounds to an integer held in the low bits
  constexpr double kLog2e = 1.4426950408889634;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;  // trailing zeros: k * kLn2Hi is exact
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  constexpr std::int64_t kShifterBits = 0x4338000000000000LL;
  for (Eigen::Index i = 0; i < count; ++i) {
    const double v = x[i];
    double k = v * kLog2e + kShifter;
    std::int64_t k_bits;
    std::memcpy(&k_bits, &k, sizeof k);
    k -= kShifter;
    // v = k ln2 + r with |r| <= ln2 / 2; exp(r) by its Taylor series to r^12 (error < 2e-16).
    const double r = (v - k * kLn2Hi) - k * kLn2Lo;
    double p = 1.0 / 479001600.0;
    p = p * r + 1.0 / 39916800.0;
    p = p * r + 1.0 / 3628800.0;
    p = p * r + 1.0 / 362880.0;
    p = p * r + 1.0 / 40320.0;
    p = p * r + 1.0 / 5040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // 2^k built directly in the exponent field.
    const std::int64_t scale_bits = (k_bits - kShifterBits + 1023) << 52;
    double scale;
    std::memcpy(&scale, &scale_bits, sizeof scale);
    x[i] = p * scale;
  }
}

// x[i] = log(x[i]) for positive normal x[i] (absolute error below 4e-16 · max(1, |log x|)).
[[gnu::always_inline]] inline void LogInPlace(double* x, Eigen::Index count) {
  // Adding this to the bits carries into the exponent exactly when the mantissa passes sqrt(2), so
  // x = 2^e m with m in [sqrt(1/2), sqrt(2)) without a compare (SSE2 has no 64-bit compares).
  constexpr std::uint64_t kOffset = 0x3FF0000000000000ULL - 0x3FE6A09E667F3BCDULL;
  constexpr std::uint64_t kTwo52Bits = 0x4330000000000000ULL;  // 2^52
  constexpr double kTwo52PlusBias = 0x1p52 + 1023.0;
  constexpr double kLn2Hi = 6.93147180369123816490e-01;
  constexpr double kLn2Lo = 1.90821492927058770002e-10;
  for (Eigen::Index i = 0; i < count; ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, &x[i], sizeof bits);
    const std::uint64_t biased_exponent = (bits + kOffset) >> 52;
    const std::uint64_t mantissa_bits = bits - ((biased_exponent - 1023) << 52);
    const std::uint64_t exponent_bits = biased_exponent | kTwo52Bits;
    double m, e;
    std::memcpy(&m, &mantissa_bits, sizeof m);
    std::memcpy(&e, &exponent_bits, sizeof e);
    e -= kTwo52PlusBias;
    // log m = 2 atanh(s), s = (m − 1)/(m + 1), |s| <= 0.1716: odd series to s^19 (error < 1e-17).
    const double f = m - 1.0;
    const double s = f / (2.0 + f);
    const double s2 = s * s;
    double p = 1.0 / 19.0;
    p = p * s2 + 1.0 / 17.0;
    p = p * s2 + 1.0 / 15.0;
    p = p * s2 + 1.0 / 13.0;
    p = p * s2 + 1.0 / 11.0;
    p = p * s2 + 1.0 / 9.0;
    p = p * s2 + 1.0 / 7.0;
    p = p * s2 + 1.0 / 5.0;
    p = p * s2 + 1.0 / 3.0;
    const double log_m = 2.0 * s + 2.0 * s * s2 * p;
    x[i] = e * kLn2Hi + (log_m + e * kLn2Lo);
  }
}

}  // namespace vector_math
}  // namespace dempref
