#include "learning/simulated_human.hpp"

#include <gtest/gtest.h>

#include <map>
#include <random>
#include <stdexcept>

namespace dempref {
namespace {

TEST(SimulatedHumanTest, OptimalRanksByTrueReward) {
  OptimalHuman human(Eigen::Vector2d(1.0, -0.5));
  Eigen::MatrixXd options(4, 2);
  options << 0.0, 0.0,  // 0
      1.0, 0.0,         // 1.0
      0.0, 1.0,         // −0.5
      1.0, -1.0;        // 1.5
  EXPECT_EQ(human.Respond(options, AnswerModel::kRanking), (Answer{3, 1, 0, 2}));
  EXPECT_EQ(human.Respond(options, AnswerModel::kPickBest), (Answer{3}));
  EXPECT_EQ(human.Respond(options.topRows(2), AnswerModel::kApproxPair), (Answer{1}));
}

TEST(SimulatedHumanTest, OptimalBreaksTiesByLowerIndex) {
  OptimalHuman human(Eigen::Vector2d(1.0, 0.0));
  Eigen::MatrixXd options(3, 2);
  options << 0.5, 1.0, 2.0, 0.0, 0.5, -3.0;  // options 0 and 2 tie
  EXPECT_EQ(human.Respond(options, AnswerModel::kRanking), (Answer{1, 0, 2}));
  EXPECT_EQ(human.Respond(Eigen::MatrixXd::Zero(3, 2), AnswerModel::kRanking), (Answer{0, 1, 2}));
}

TEST(SimulatedHumanTest, OptimalRankingIsSortedForRandomQueries) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  const Eigen::Vector3d w(0.3, -0.8, 0.5);
  OptimalHuman human(w);
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::MatrixXd options(5, 3);
    for (int i = 0; i < 5; ++i) {
      for (int j = 0; j < 3; ++j) options(i, j) = uniform(rng);
    }
    const Answer ranking = human.Respond(options, AnswerModel::kRanking);
    ASSERT_NO_THROW(ValidateAnswer(AnswerModel::kRanking, 5, ranking));
    for (int k = 0; k + 1 < 5; ++k) {
      EXPECT_GE(options.row(ranking[k]).dot(w), options.row(ranking[k + 1]).dot(w));
    }
  }
}

// Chi-square statistic of observed answer counts against the model's probabilities.
double ChiSquare(const std::map<Answer, int>& counts, const std::vector<Answer>& answers,
                 const Eigen::VectorXd& p, int draws) {
  double chi2 = 0.0;
  for (size_t a = 0; a < answers.size(); ++a) {
    const auto found = counts.find(answers[a]);
    const double observed = found == counts.end() ? 0.0 : found->second;
    const double expected = draws * p[a];
    chi2 += (observed - expected) * (observed - expected) / expected;
  }
  return chi2;
}

TEST(SimulatedHumanTest, NoisyFrequenciesMatchPlackettLuce) {
  const Eigen::Vector2d w(0.6, 0.8);
  const double beta = 2.0;
  Eigen::MatrixXd options(3, 2);
  options << 0.2, 0.1, -0.3, 0.5, 0.6, -0.4;
  NoisyHuman human(w, beta, 42);
  const int draws = 30000;
  std::map<Answer, int> counts;
  for (int t = 0; t < draws; ++t) ++counts[human.Respond(options, AnswerModel::kRanking)];
  const std::vector<Answer> answers = AllAnswers(AnswerModel::kRanking, 3);
  const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kRanking, beta, options * w);
  EXPECT_EQ(counts.size(), answers.size());
  // 5 degrees of freedom: P(χ² > 25) ≈ 1.4e-4.
  EXPECT_LT(ChiSquare(counts, answers, p, draws), 25.0);
}

TEST(SimulatedHumanTest, NoisyPicksMatchSoftmax) {
  const Eigen::Vector3d w(1.0, 0.0, -1.0);
  const double beta = 1.5;
  Eigen::MatrixXd options(4, 3);
  options << 0.1, 0.2, 0.3, 0.9, -0.2, 0.0, -0.5, 0.5, 0.5, 0.3, 0.3, -0.6;
  NoisyHuman human(w, beta, 7);
  const int draws = 30000;
  std::map<Answer, int> counts;
  for (int t = 0; t < draws; ++t) ++counts[human.Respond(options, AnswerModel::kPickBest)];
  const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kPickBest, beta, options * w);
  // 3 degrees of freedom: P(χ² > 21) ≈ 1e-4.
  EXPECT_LT(ChiSquare(counts, AllAnswers(AnswerModel::kPickBest, 4), p, draws), 21.0);
}

TEST(SimulatedHumanTest, NoisyIsReproducibleAndNearlyOptimalWhenRational) {
  const Eigen::Vector2d w(0.6, -0.8);
  Eigen::MatrixXd options(3, 2);
  options << 1.0, 0.0, 0.0, 1.0, -1.0, -1.0;
  NoisyHuman a(w, 1.0, 5), b(w, 1.0, 5);
  for (int t = 0; t < 100; ++t) {
    EXPECT_EQ(a.Respond(options, AnswerModel::kRanking), b.Respond(options, AnswerModel::kRanking));
  }
  NoisyHuman rational(w, 1e4, 3);
  OptimalHuman optimal(w);
  for (int t = 0; t < 20; ++t) {
    EXPECT_EQ(rational.Respond(options, AnswerModel::kRanking),
              optimal.Respond(options, AnswerModel::kRanking));
    EXPECT_EQ(rational.Respond(options.topRows(2), AnswerModel::kApproxPair).size(), 1u);
  }
}

TEST(SimulatedHumanTest, BadInputThrows) {
  OptimalHuman optimal(Eigen::Vector2d(1.0, 0.0));
  EXPECT_THROW(optimal.Respond(Eigen::MatrixXd::Zero(3, 3), AnswerModel::kRanking),
               std::invalid_argument);
  EXPECT_THROW(optimal.Respond(Eigen::MatrixXd::Zero(3, 2), AnswerModel::kApproxPair),
               std::invalid_argument);
  EXPECT_THROW(optimal.Respond(Eigen::MatrixXd::Zero(1, 2), AnswerModel::kPickBest),
               std::invalid_argument);
  EXPECT_THROW(NoisyHuman(Eigen::Vector2d(1.0, 0.0), -1.0, 0), std::invalid_argument);
  EXPECT_THROW(OptimalHuman(Eigen::VectorXd{}), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
