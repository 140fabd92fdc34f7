#include "learning/vector_math.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace dempref {
namespace {

TEST(VectorMathTest, ExpMatchesLibmOnItsRange) {
  std::mt19937_64 rng(1);
  for (double limit : {700.0, 20.0, 1.0, 1e-6}) {
    std::uniform_real_distribution<double> uniform(-limit, limit);
    std::vector<double> x(10001);
    for (double& v : x) v = uniform(rng);
    x[0] = 0.0;
    x[1] = -limit;
    x[2] = limit;
    std::vector<double> y = x;
    vector_math::ExpInPlace(y.data(), static_cast<Eigen::Index>(y.size()));
    for (size_t i = 0; i < x.size(); ++i) {
      const double expected = std::exp(x[i]);
      ASSERT_NEAR(y[i], expected, 1e-15 * expected) << "exp(" << x[i] << ")";
    }
  }
}

TEST(VectorMathTest, LogMatchesLibmOverTheNormalRange) {
  std::mt19937_64 rng(2);
  for (double log_limit : {690.0, 5.0, 1e-6}) {
    std::uniform_real_distribution<double> uniform(-log_limit, log_limit);
    std::vector<double> x(10001);
    for (double& v : x) v = std::exp(uniform(rng));
    x[0] = 1.0;
    x[1] = std::sqrt(2.0);
    x[2] = std::sqrt(0.5);
    std::vector<double> y = x;
    vector_math::LogInPlace(y.data(), static_cast<Eigen::Index>(y.size()));
    for (size_t i = 0; i < x.size(); ++i) {
      const double expected = std::log(x[i]);
      ASSERT_NEAR(y[i], expected, 5e-16 * std::max(1.0, std::abs(expected)))
          << "log(" << x[i] << ")";
    }
  }
}

}  // namespace
}  // namespace dempref
