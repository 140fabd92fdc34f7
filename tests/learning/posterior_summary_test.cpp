#include "learning/posterior_summary.hpp"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

namespace dempref {
namespace {

TEST(PosteriorSummaryTest, MeanIsNormalisedAndVarianceIsPerDimension) {
  Eigen::MatrixXd samples(4, 2);
  samples << 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0;
  const PosteriorSummary summary = SummarizeSamples(samples);
  EXPECT_NEAR(summary.mean[0], std::sqrt(0.5), 1e-15);
  EXPECT_NEAR(summary.mean[1], std::sqrt(0.5), 1e-15);
  // Population variance: each coordinate is 0 or 1 half the time.
  EXPECT_NEAR(summary.variance[0], 0.25, 1e-15);
  EXPECT_NEAR(summary.variance[1], 0.25, 1e-15);
}

TEST(PosteriorSummaryTest, VarianceOfUniformDirectionsSumsToOne) {
  // As the reference notes: without data, per-dimension variances of unit samples sum to ~1.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd samples(20000, 4);
  for (int s = 0; s < samples.rows(); ++s) {
    for (int j = 0; j < 4; ++j) samples(s, j) = normal(rng);
    samples.row(s).normalize();
  }
  EXPECT_NEAR(SummarizeSamples(samples).variance.sum(), 1.0, 0.01);
}

TEST(PosteriorSummaryTest, ExpectedCosine) {
  Eigen::MatrixXd samples(3, 2);
  samples << 0.5, 0.0, 0.0, 2.0, -1.0, 0.0;
  // cos with (1, 0): 1, 0, −1; the length of w_true does not matter.
  EXPECT_NEAR(ExpectedCosine(samples, Eigen::Vector2d(3.0, 0.0)), 0.0, 1e-15);
  EXPECT_NEAR(ExpectedCosine(samples.topRows(1), Eigen::Vector2d(0.1, 0.0)), 1.0, 1e-15);
  EXPECT_NEAR(ExpectedCosine(samples.middleRows(1, 1), Eigen::Vector2d(1.0, 1.0)), std::sqrt(0.5),
              1e-15);
}

TEST(PosteriorSummaryTest, BadInputThrows) {
  const Eigen::MatrixXd samples = Eigen::MatrixXd::Ones(3, 2);
  EXPECT_THROW(ExpectedCosine(samples, Eigen::Vector3d(1, 0, 0)), std::invalid_argument);
  EXPECT_THROW(ExpectedCosine(samples, Eigen::Vector2d(0, 0)), std::invalid_argument);
  Eigen::MatrixXd with_zero = samples;
  with_zero.row(1).setZero();
  EXPECT_THROW(ExpectedCosine(with_zero, Eigen::Vector2d(1, 0)), std::invalid_argument);
  EXPECT_THROW(SummarizeSamples(Eigen::MatrixXd(0, 2)), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
