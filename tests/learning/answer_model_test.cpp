#include "learning/answer_model.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <stdexcept>
#include <string>

namespace dempref {
namespace {

Eigen::VectorXd RandomRewards(int n, double scale, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-scale, scale);
  Eigen::VectorXd rewards(n);
  for (int i = 0; i < n; ++i) rewards[i] = uniform(rng);
  return rewards;
}

// The error message of `call`, or "" if it did not throw std::invalid_argument.
template <typename Call>
std::string ErrorOf(Call call) {
  try {
    call();
  } catch (const std::invalid_argument& error) {
    return error.what();
  }
  return "";
}

TEST(AnswerModelTest, NamesRoundTrip) {
  for (AnswerModel model :
       {AnswerModel::kPickBest, AnswerModel::kRanking, AnswerModel::kApproxPair}) {
    EXPECT_EQ(AnswerModelFromString(ToString(model)), model);
  }
  const std::string message = ErrorOf([] { AnswerModelFromString("rank"); });
  EXPECT_NE(message.find("rank"), std::string::npos) << message;
}

TEST(AnswerModelTest, FormatAnswerWritesTheIndicesBestFirst) {
  EXPECT_EQ(FormatAnswer({2, 0, 1}), "2 0 1");
  EXPECT_EQ(FormatAnswer({1}), "1");  // a pick
  EXPECT_EQ(FormatAnswer({}), "");
  EXPECT_EQ(FormatAnswer({3, 1, 0, 2}, ';'), "3;1;0;2");  // the session CSV's column
}

TEST(AnswerModelTest, AllAnswersAreEveryRankingInLexicographicOrder) {
  int factorial = 1;
  for (int n = 2; n <= 6; ++n) {
    factorial *= n;
    const std::vector<Answer> answers = AllAnswers(AnswerModel::kRanking, n);
    ASSERT_EQ(static_cast<int>(answers.size()), factorial);
    EXPECT_TRUE(std::is_sorted(answers.begin(), answers.end()));
    EXPECT_EQ(std::set<Answer>(answers.begin(), answers.end()).size(), answers.size());
    for (const Answer& answer : answers)
      EXPECT_NO_THROW(ValidateAnswer(AnswerModel::kRanking, n, answer));
  }
  const std::vector<Answer> three = AllAnswers(AnswerModel::kRanking, 3);
  EXPECT_EQ(three.front(), (Answer{0, 1, 2}));
  EXPECT_EQ(three[1], (Answer{0, 2, 1}));
  EXPECT_EQ(three.back(), (Answer{2, 1, 0}));
}

TEST(AnswerModelTest, AllAnswersForPicks) {
  EXPECT_EQ(AllAnswers(AnswerModel::kPickBest, 4), (std::vector<Answer>{{0}, {1}, {2}, {3}}));
  EXPECT_EQ(AllAnswers(AnswerModel::kApproxPair, 2), (std::vector<Answer>{{0}, {1}}));
  EXPECT_THROW(AllAnswers(AnswerModel::kApproxPair, 3), std::invalid_argument);
  EXPECT_THROW(AllAnswers(AnswerModel::kPickBest, 1), std::invalid_argument);
  EXPECT_THROW(AllAnswers(AnswerModel::kRanking, kMaxRankingOptions + 1), std::invalid_argument);
}

TEST(AnswerModelTest, ValidateAnswerSaysWhatIsWrong) {
  std::string message = ErrorOf([] { ValidateAnswer(AnswerModel::kRanking, 3, {0, 2, 0}); });
  EXPECT_NE(message.find("duplicate index 0"), std::string::npos) << message;
  message = ErrorOf([] { ValidateAnswer(AnswerModel::kRanking, 3, {0, 3, 1}); });
  EXPECT_NE(message.find("index 3"), std::string::npos) << message;
  EXPECT_NE(message.find("out of range"), std::string::npos) << message;
  message = ErrorOf([] { ValidateAnswer(AnswerModel::kRanking, 3, {0, 1}); });
  EXPECT_NE(message.find("must hold 3"), std::string::npos) << message;
  message = ErrorOf([] { ValidateAnswer(AnswerModel::kPickBest, 3, {0, 1}); });
  EXPECT_NE(message.find("must hold 1"), std::string::npos) << message;
  message = ErrorOf([] { ValidateAnswer(AnswerModel::kPickBest, 3, {-2}); });
  EXPECT_NE(message.find("out of range"), std::string::npos) << message;
  // -1 is "about the same", refused by name where the model has no such answer.
  message = ErrorOf([] { ValidateAnswer(AnswerModel::kPickBest, 3, {-1}); });
  EXPECT_NE(message.find("\"about the same\" (index -1) is not an answer of the pick_best"),
            std::string::npos)
      << message;
  message = ErrorOf([] { ValidateAnswer(AnswerModel::kApproxPair, 3, {0}); });
  EXPECT_NE(message.find("exactly 2 options"), std::string::npos) << message;
  EXPECT_NO_THROW(ValidateAnswer(AnswerModel::kPickBest, 3, {2}));
  EXPECT_NO_THROW(ValidateAnswer(AnswerModel::kRanking, 4, {3, 1, 0, 2}));
}

TEST(AnswerModelTest, PlackettLuceProbabilitiesSumToOne) {
  std::mt19937_64 rng(1);
  for (int n = 2; n <= 5; ++n) {
    for (double scale : {0.1, 1.0, 10.0, 1e3, 1e6}) {
      for (int trial = 0; trial < 5; ++trial) {
        const Eigen::VectorXd rewards = RandomRewards(n, scale, rng);
        const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kRanking, 5.0, rewards);
        ASSERT_TRUE(p.allFinite()) << "n=" << n << " scale=" << scale;
        EXPECT_GE(p.minCoeff(), 0.0);
        EXPECT_NEAR(p.sum(), 1.0, 1e-12) << "n=" << n << " scale=" << scale;
        // Every log-likelihood finite (no −inf from underflow or NaN from overflow) and <= 0.
        for (const Answer& answer : AllAnswers(AnswerModel::kRanking, n)) {
          const double log_p =
              AnswerLogLikelihoodFromRewards(AnswerModel::kRanking, 5.0, rewards, answer);
          EXPECT_TRUE(std::isfinite(log_p));
          EXPECT_LE(log_p, 1e-15);
        }
      }
    }
  }
}

TEST(AnswerModelTest, PlackettLuceMatchesItsProductForm) {
  // P(σ) = Π_k exp(β r_σk) / Σ_{l ≥ k} exp(β r_σl), written out for moderate rewards.
  std::mt19937_64 rng(2);
  const double beta = 1.7;
  for (int n = 2; n <= 5; ++n) {
    const Eigen::VectorXd rewards = RandomRewards(n, 2.0, rng);
    for (const Answer& answer : AllAnswers(AnswerModel::kRanking, n)) {
      double p = 1.0;
      for (int k = 0; k < n; ++k) {
        double denominator = 0.0;
        for (int l = k; l < n; ++l) denominator += std::exp(beta * rewards[answer[l]]);
        p *= std::exp(beta * rewards[answer[k]]) / denominator;
      }
      EXPECT_NEAR(AnswerLogLikelihoodFromRewards(AnswerModel::kRanking, beta, rewards, answer),
                  std::log(p), 1e-12);
    }
  }
}

TEST(AnswerModelTest, SoftmaxSumsToOneAndMatchesItsFormula) {
  std::mt19937_64 rng(3);
  for (int n = 2; n <= 6; ++n) {
    for (double scale : {0.5, 5.0, 1e4}) {
      const Eigen::VectorXd rewards = RandomRewards(n, scale, rng);
      const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kPickBest, 3.0, rewards);
      ASSERT_TRUE(p.allFinite());
      EXPECT_NEAR(p.sum(), 1.0, 1e-12);
      if (scale < 10.0) {
        const Eigen::ArrayXd e = (3.0 * rewards.array()).exp();
        for (int i = 0; i < n; ++i) EXPECT_NEAR(p[i], e[i] / e.sum(), 1e-12);
      }
    }
  }
}

TEST(AnswerModelTest, TwoOptionRankingIsAPick) {
  const Eigen::Vector2d rewards(0.3, -1.2);
  for (int best = 0; best < 2; ++best) {
    EXPECT_NEAR(
        AnswerLogLikelihoodFromRewards(AnswerModel::kRanking, 2.0, rewards, {best, 1 - best}),
        AnswerLogLikelihoodFromRewards(AnswerModel::kPickBest, 2.0, rewards, {best}), 1e-14);
  }
}

TEST(AnswerModelTest, ApproxPairMatchesItsFormula) {
  std::mt19937_64 rng(4);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd rewards = RandomRewards(2, 3.0, rng);
    const double beta = 5.0;
    for (int best = 0; best < 2; ++best) {
      const double expected = std::min(1.0, std::exp(beta * (rewards[best] - rewards[1 - best])));
      EXPECT_NEAR(
          std::exp(AnswerLogLikelihoodFromRewards(AnswerModel::kApproxPair, beta, rewards, {best})),
          expected, 1e-14);
    }
    // The approximation does not normalise: one side is always exactly 1.
    const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kApproxPair, beta, rewards);
    EXPECT_DOUBLE_EQ(p.maxCoeff(), 1.0);
  }
}

TEST(AnswerModelTest, LikelihoodFromWeightsUsesRewardsOfTheOptions) {
  Eigen::MatrixXd options(3, 2);
  options << 1.0, 0.0, 0.0, 1.0, 0.5, 0.5;
  const Eigen::Vector2d w(0.6, -0.2);
  const Eigen::Vector3d rewards = options * w;
  EXPECT_DOUBLE_EQ(AnswerLogLikelihood(AnswerModel::kRanking, 5.0, w, options, {2, 0, 1}),
                   AnswerLogLikelihoodFromRewards(AnswerModel::kRanking, 5.0, rewards, {2, 0, 1}));
  EXPECT_THROW(
      AnswerLogLikelihood(AnswerModel::kRanking, 5.0, Eigen::Vector3d::Zero(), options, {2, 0, 1}),
      std::invalid_argument);
  EXPECT_THROW(AnswerLogLikelihoodFromRewards(AnswerModel::kRanking, NAN, rewards, {2, 0, 1}),
               std::invalid_argument);
}

}  // namespace
}  // namespace dempref
