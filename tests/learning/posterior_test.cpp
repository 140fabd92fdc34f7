#include "learning/posterior.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace dempref {
namespace {

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) m(i, j) = uniform(rng);
  }
  return m;
}

// A point drawn uniformly-ish inside the unit ball of `dim` dimensions.
Eigen::VectorXd InsideBall(int dim, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::VectorXd w(dim);
  do {
    for (int j = 0; j < dim; ++j) w[j] = uniform(rng);
  } while (w.squaredNorm() >= 1.0);
  return w;
}

PosteriorModel MixedModel(std::mt19937_64& rng) {
  PosteriorModel model(3);
  model.beta_demo = 0.3;
  model.beta_pref = 4.0;
  model.AddDemonstration(Eigen::Vector3d(1.0, -2.0, 0.5));
  model.AddDemonstration(Eigen::Vector3d(0.5, 0.5, 3.0));
  model.AddAnswer({RandomMatrix(3, 3, rng), {2, 0, 1}, AnswerModel::kRanking});
  model.AddAnswer({RandomMatrix(4, 3, rng), {1}, AnswerModel::kPickBest});
  model.AddAnswer({RandomMatrix(2, 3, rng), {1}, AnswerModel::kApproxPair});
  model.AddAnswer({RandomMatrix(2, 3, rng), {0, 1}, AnswerModel::kRanking});
  return model;
}

TEST(PosteriorTest, EmptyModelIsUniformOnTheOpenBall) {
  const PosteriorModel model(2);
  EXPECT_EQ(model.LogDensity(Eigen::Vector2d(0.0, 0.0)), 0.0);
  EXPECT_EQ(model.LogDensity(Eigen::Vector2d(0.6, -0.7)), 0.0);
  EXPECT_EQ(model.LogDensity(Eigen::Vector2d(1.0, 0.0)), -INFINITY);  // the boundary is outside
  EXPECT_EQ(model.LogDensity(Eigen::Vector2d(0.8, 0.8)), -INFINITY);
}

TEST(PosteriorTest, LogDensityIsDemoTermPlusAnswerLikelihoods) {
  std::mt19937_64 rng(5);
  const PosteriorModel model = MixedModel(rng);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd w = InsideBall(3, rng);
    // Written out from the formulas: β_D w·ΣΦ_demo, then each answer with β_R.
    double expected = 0.3 * w.dot(Eigen::Vector3d(1.5, -1.5, 3.5));
    {
      const Eigen::VectorXd r = 4.0 * model.queries[0].options * w;  // ranking (2, 0, 1)
      expected += r[2] - std::log(std::exp(r[0]) + std::exp(r[1]) + std::exp(r[2]));
      expected += r[0] - std::log(std::exp(r[0]) + std::exp(r[1]));
    }
    {
      const Eigen::VectorXd r = 4.0 * model.queries[1].options * w;  // pick 1 of 4
      expected += r[1] - std::log(r.array().exp().sum());
    }
    {
      const Eigen::VectorXd r = 4.0 * model.queries[2].options * w;  // approx, 1 over 0
      expected += std::min(0.0, r[1] - r[0]);
    }
    {
      const Eigen::VectorXd r = 4.0 * model.queries[3].options * w;  // ranking (0, 1)
      expected += r[0] - std::log(std::exp(r[0]) + std::exp(r[1]));
    }
    EXPECT_NEAR(model.LogDensity(w), expected, 1e-12);
  }
}

TEST(PosteriorTest, CompiledDensityEqualsTheModel) {
  std::mt19937_64 rng(6);
  PosteriorModel model = MixedModel(rng);
  // Queries whose rewards differ hugely exercise the compiled ranking's fallback path.
  Eigen::MatrixXd far(3, 3);
  far << 400.0, 0.0, 0.0, -400.0, 0.0, 0.0, 0.0, 0.0, 0.0;
  model.AddAnswer({far, {1, 2, 0}, AnswerModel::kRanking});
  model.AddAnswer({RandomMatrix(5, 3, rng), {4, 0, 3, 1, 2}, AnswerModel::kRanking});
  const CompiledPosterior compiled(model);
  Eigen::VectorXd scratch;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd w = InsideBall(3, rng);
    const double expected = model.LogDensity(w);
    EXPECT_NEAR(compiled.LogDensity(w, &scratch), expected,
                1e-10 * std::max(1.0, std::abs(expected)));
  }
  EXPECT_EQ(compiled.LogDensity(Eigen::Vector3d(0.0, 1.0, 0.0), &scratch), -INFINITY);
  EXPECT_THROW(compiled.LogDensity(Eigen::Vector2d(0.0, 0.0), &scratch), std::invalid_argument);
}

TEST(PosteriorTest, AddAnswerValidates) {
  PosteriorModel model(3);
  auto message_of = [&model](AnsweredQuery query) {
    try {
      model.AddAnswer(std::move(query));
    } catch (const std::invalid_argument& error) {
      return std::string(error.what());
    }
    return std::string();
  };
  std::string message = message_of({Eigen::MatrixXd::Zero(2, 4), {0, 1}, AnswerModel::kRanking});
  EXPECT_NE(message.find("4 features"), std::string::npos) << message;
  message = message_of({Eigen::MatrixXd::Zero(3, 3), {0, 0, 1}, AnswerModel::kRanking});
  EXPECT_NE(message.find("duplicate"), std::string::npos) << message;
  message = message_of({Eigen::MatrixXd::Zero(3, 3), {0}, AnswerModel::kApproxPair});
  EXPECT_NE(message.find("exactly 2"), std::string::npos) << message;
  Eigen::MatrixXd bad = Eigen::MatrixXd::Zero(2, 3);
  bad(1, 2) = NAN;
  message = message_of({bad, {0}, AnswerModel::kPickBest});
  EXPECT_NE(message.find("non-finite"), std::string::npos) << message;
  EXPECT_TRUE(model.queries.empty());
  EXPECT_EQ(message_of({Eigen::MatrixXd::Zero(3, 3), {2}, AnswerModel::kPickBest}), "");
  EXPECT_EQ(model.queries.size(), 1u);
}

TEST(PosteriorTest, AddDemonstrationChecksSize) {
  PosteriorModel model(2);
  EXPECT_THROW(model.AddDemonstration(Eigen::Vector3d::Zero()), std::invalid_argument);
  model.AddDemonstration(Eigen::Vector2d(1.0, 2.0));
  model.AddDemonstration(Eigen::Vector2d(0.5, -1.0));
  EXPECT_TRUE(model.demo_feature_sum.isApprox(Eigen::Vector2d(1.5, 1.0)));
  EXPECT_THROW(model.LogDensity(Eigen::Vector3d::Zero()), std::invalid_argument);
}

TEST(PosteriorTest, IsValidExplains) {
  std::string why;
  EXPECT_FALSE(PosteriorModel(0).IsValid(&why));
  EXPECT_NE(why.find("dim"), std::string::npos);
  PosteriorModel model(2);
  EXPECT_TRUE(model.IsValid(&why));
  model.beta_pref = -1.0;
  EXPECT_FALSE(model.IsValid(&why));
  EXPECT_NE(why.find("beta_pref"), std::string::npos);
  model.beta_pref = 5.0;
  model.queries.push_back(
      {Eigen::MatrixXd::Zero(2, 2), {0, 2}, AnswerModel::kRanking});  // bypasses AddAnswer
  EXPECT_FALSE(model.IsValid(&why));
  EXPECT_NE(why.find("query 0"), std::string::npos) << why;
  EXPECT_THROW(CompiledPosterior{model}, std::invalid_argument);
}

}  // namespace
}  // namespace dempref
