// "About the same" weak answers (docs/weak_answers.md): the two weak answer models' likelihoods,
// the posterior terms they add, and the simulated people who give them.

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <stdexcept>
#include <string>

#include "../error_of.hpp"
#include "learning/answer_model.hpp"
#include "learning/posterior.hpp"
#include "learning/simulated_human.hpp"

namespace dempref {
namespace {

using testing::ErrorOf;

Eigen::VectorXd RandomVector(int n, double scale, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> uniform(-scale, scale);
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = uniform(rng);
  return v;
}

Eigen::MatrixXd RandomMatrix(int rows, int cols, std::mt19937_64& rng) {
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < rows; ++i) m.row(i) = RandomVector(cols, 1.0, rng).transpose();
  return m;
}

TEST(WeakAnswersTest, NamesRoundTripAndOnlyTheWeakModelsAllowTheTie) {
  for (AnswerModel model : {AnswerModel::kPickBestWeak, AnswerModel::kApproxPairWeak}) {
    EXPECT_EQ(AnswerModelFromString(ToString(model)), model);
    EXPECT_TRUE(AllowsAboutTheSame(model));
  }
  EXPECT_EQ(ToString(AnswerModel::kPickBestWeak), "pick_best_weak");
  EXPECT_EQ(ToString(AnswerModel::kApproxPairWeak), "approx_pair_weak");
  for (AnswerModel model :
       {AnswerModel::kPickBest, AnswerModel::kRanking, AnswerModel::kApproxPair}) {
    EXPECT_FALSE(AllowsAboutTheSame(model));
    EXPECT_EQ(StrictModel(model), model);
  }
  EXPECT_EQ(StrictModel(AnswerModel::kPickBestWeak), AnswerModel::kPickBest);
  EXPECT_EQ(StrictModel(AnswerModel::kApproxPairWeak), AnswerModel::kApproxPair);
  EXPECT_EQ(FormatAnswer({kAboutTheSame}), "same");
}

TEST(WeakAnswersTest, AllAnswersAreThePicksThenTheTie) {
  const std::vector<Answer> answers = AllAnswers(AnswerModel::kPickBestWeak, 3);
  ASSERT_EQ(answers.size(), 4u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(answers[i], Answer{i});
  EXPECT_EQ(answers[3], Answer{kAboutTheSame});
  EXPECT_EQ(AllAnswers(AnswerModel::kApproxPairWeak, 2).size(), 3u);
  EXPECT_THROW(AllAnswers(AnswerModel::kApproxPairWeak, 3), std::invalid_argument);
}

TEST(WeakAnswersTest, ATieIsRefusedByNameWhereTheModelDoesNotAllowIt) {
  for (AnswerModel model : {AnswerModel::kPickBest, AnswerModel::kApproxPair}) {
    const std::string error = ErrorOf([&] { ValidateAnswer(model, 2, {kAboutTheSame}); });
    EXPECT_NE(error.find("\"about the same\""), std::string::npos) << error;
    EXPECT_NE(error.find("is not an answer of the " + ToString(model)), std::string::npos) << error;
    EXPECT_NE(error.find("pick_best_weak"), std::string::npos) << error;
  }
  // A ranking of length n cannot hold a tie either (the length check comes first).
  EXPECT_NE(ErrorOf([] {
              ValidateAnswer(AnswerModel::kRanking, 2, {kAboutTheSame, 0});
            }).find("\"about the same\""),
            std::string::npos);
  for (AnswerModel model : {AnswerModel::kPickBestWeak, AnswerModel::kApproxPairWeak}) {
    EXPECT_EQ(ErrorOf([&] { ValidateAnswer(model, 2, {kAboutTheSame}); }), "");
    EXPECT_EQ(ErrorOf([&] { ValidateAnswer(model, 2, {1}); }), "");
    EXPECT_NE(ErrorOf([&] { ValidateAnswer(model, 2, {-2}); }).find("out of range"),
              std::string::npos);
    EXPECT_NE(ErrorOf([&] {
                ValidateAnswer(model, 2, {kAboutTheSame, 0});
              }).find("must hold 1"),
              std::string::npos);
    EXPECT_NE(ErrorOf([&] { ValidateAnswer(model, 2, {}); }).find("-1 for \"about the same\""),
              std::string::npos);
  }
  EXPECT_NE(ErrorOf([] {
              ValidateAnswer(AnswerModel::kApproxPairWeak, 3, {0});
            }).find("approx_pair_weak model needs exactly 2 options"),
            std::string::npos);
}

TEST(WeakAnswersTest, PickBestWeakIsNormalisedAndMatchesDavidsonLuce) {
  std::mt19937_64 rng(1);
  const double nu = kAboutTheSameWeight;
  for (int n = 2; n <= 5; ++n) {
    for (double scale : {0.01, 1.0, 30.0, 400.0}) {
      const Eigen::VectorXd rewards = RandomVector(n, scale, rng);
      const double beta = 3.0;
      const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kPickBestWeak, beta, rewards);
      ASSERT_EQ(p.size(), n + 1);
      EXPECT_NEAR(p.sum(), 1.0, 1e-12) << "n=" << n << " scale=" << scale;
      EXPECT_TRUE(p.allFinite());
      if (scale > 30.0) continue;  // the direct formula below overflows
      // P(i) = e^{βr_i} / Z, P(tie) = ν (Π e^{βr_i})^{1/n} / Z.
      const Eigen::ArrayXd e = (beta * rewards.array()).exp();
      const double tie = nu * std::exp(beta * rewards.mean());
      const double z = e.sum() + tie;
      for (int i = 0; i < n; ++i) EXPECT_NEAR(p[i], e[i] / z, 1e-12);
      EXPECT_NEAR(p[n], tie / z, 1e-12);
    }
  }
  // Equal rewards: the tie is as likely as each pick (ν = 1).
  const Eigen::VectorXd p =
      AnswerProbabilities(AnswerModel::kPickBestWeak, 5.0, Eigen::Vector3d(0.7, 0.7, 0.7));
  for (int a = 0; a < 4; ++a) EXPECT_NEAR(p[a], 1.0 / (3.0 + nu), 1e-15);
}

TEST(WeakAnswersTest, TwoOptionTieIsDavidsonsAndPeaksAtEqualRewards) {
  const double nu = kAboutTheSameWeight;
  double previous = 1.0;
  for (double delta : {0.0, 0.05, 0.3, 1.0, 4.0, 20.0}) {
    const double beta = 2.0;
    const Eigen::Vector2d rewards(0.3 + delta, 0.3);
    const double expected = nu / (2.0 * std::cosh(beta * delta / 2.0) + nu);
    // Both weak models give the same tie probability (Davidson's) ...
    EXPECT_NEAR(std::exp(AnswerLogLikelihoodFromRewards(AnswerModel::kPickBestWeak, beta, rewards,
                                                        {kAboutTheSame})),
                expected, 1e-13);
    EXPECT_NEAR(std::exp(AnswerLogLikelihoodFromRewards(AnswerModel::kApproxPairWeak, beta, rewards,
                                                        {kAboutTheSame})),
                expected, 1e-13);
    // ... symmetric in the options, and falling as they differ more.
    EXPECT_NEAR(ApproxPairTieLogProbability(beta * delta),
                ApproxPairTieLogProbability(-beta * delta), 1e-15);
    EXPECT_LE(expected, previous);
    previous = expected;
    // approx_pair_weak's picks are approx_pair's.
    for (int pick : {0, 1}) {
      EXPECT_EQ(AnswerLogLikelihoodFromRewards(AnswerModel::kApproxPairWeak, beta, rewards, {pick}),
                AnswerLogLikelihoodFromRewards(AnswerModel::kApproxPair, beta, rewards, {pick}));
    }
  }
  EXPECT_NEAR(std::exp(ApproxPairTieLogProbability(0.0)), nu / (2.0 + nu), 1e-15);
  // Far apart: log P ≈ log ν − |d|/2, finite where cosh overflows.
  EXPECT_NEAR(ApproxPairTieLogProbability(4000.0), std::log(nu) - 2000.0, 1e-9);
  EXPECT_NEAR(ApproxPairTieLogProbability(-4000.0), std::log(nu) - 2000.0, 1e-9);
}

TEST(WeakAnswersTest, LogLikelihoodGradientMatchesFiniteDifferences) {
  // d/dr of log P(a | r): softmax over the n + 1 choices, the tie's reward the mean of the
  // options'. Checked against central differences of the model itself.
  std::mt19937_64 rng(2);
  const double beta = 2.5, h = 1e-6;
  for (int n = 2; n <= 4; ++n) {
    const Eigen::VectorXd rewards = RandomVector(n, 1.0, rng);
    const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kPickBestWeak, beta, rewards);
    for (const Answer& answer : AllAnswers(AnswerModel::kPickBestWeak, n)) {
      for (int i = 0; i < n; ++i) {
        // β([a = i] − p_i) through option i's logit, plus (β/n)([a = tie] − p_tie) through the
        // tie's (whose reward is the options' mean).
        const double own = answer[0] == i ? 1.0 : 0.0;
        const double tie = answer[0] == kAboutTheSame ? 1.0 : 0.0;
        const double analytic = beta * (own - p[i]) + beta / n * (tie - p[n]);
        Eigen::VectorXd plus = rewards, minus = rewards;
        plus[i] += h;
        minus[i] -= h;
        const double numeric =
            (AnswerLogLikelihoodFromRewards(AnswerModel::kPickBestWeak, beta, plus, answer) -
             AnswerLogLikelihoodFromRewards(AnswerModel::kPickBestWeak, beta, minus, answer)) /
            (2.0 * h);
        EXPECT_NEAR(analytic, numeric, 1e-7) << "n=" << n << " answer " << FormatAnswer(answer);
      }
    }
  }
}

TEST(WeakAnswersTest, CompiledPosteriorEqualsTheModelWithTies) {
  std::mt19937_64 rng(3);
  PosteriorModel model(3);
  model.beta_demo = 0.2;
  model.beta_pref = 4.0;
  model.AddDemonstration(Eigen::Vector3d(1.0, -2.0, 0.5));
  model.AddAnswer({RandomMatrix(3, 3, rng), {2, 0, 1}, AnswerModel::kRanking});
  model.AddAnswer({RandomMatrix(3, 3, rng), {kAboutTheSame}, AnswerModel::kPickBestWeak});
  model.AddAnswer({RandomMatrix(4, 3, rng), {2}, AnswerModel::kPickBestWeak});
  model.AddAnswer({RandomMatrix(2, 3, rng), {kAboutTheSame}, AnswerModel::kApproxPairWeak});
  model.AddAnswer({RandomMatrix(2, 3, rng), {1}, AnswerModel::kApproxPairWeak});
  Eigen::MatrixXd far(2, 3);
  far << 300.0, 0.0, 0.0, -300.0, 0.0, 0.0;  // exercises the tie's far-apart branch
  model.AddAnswer({far, {kAboutTheSame}, AnswerModel::kApproxPairWeak});
  model.AddAnswer({far, {kAboutTheSame}, AnswerModel::kPickBestWeak});
  const CompiledPosterior compiled(model);
  Eigen::VectorXd scratch;
  std::uniform_real_distribution<double> uniform(-0.57, 0.57);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d w(uniform(rng), uniform(rng), uniform(rng));
    const double expected = model.LogDensity(w);
    ASSERT_TRUE(std::isfinite(expected));
    EXPECT_NEAR(compiled.LogDensity(w, &scratch), expected,
                1e-10 * std::max(1.0, std::abs(expected)));
  }
  // A tie is refused where the model does not allow it, naming the query.
  const std::string error = ErrorOf([&] {
    model.AddAnswer({RandomMatrix(2, 3, rng), {kAboutTheSame}, AnswerModel::kPickBest});
  });
  EXPECT_NE(error.find("query 7"), std::string::npos) << error;
  EXPECT_NE(error.find("about the same"), std::string::npos) << error;
}

TEST(WeakAnswersTest, ATieFavoursWeightsThatRateTheOptionsAlike) {
  Eigen::MatrixXd options(2, 2);
  options << 1.0, 0.0, 0.0, 1.0;
  for (AnswerModel model : {AnswerModel::kPickBestWeak, AnswerModel::kApproxPairWeak}) {
    PosteriorModel posterior(2);
    posterior.AddAnswer({options, {kAboutTheSame}, model});
    const double alike = posterior.LogDensity(Eigen::Vector2d(0.6, 0.6));
    const double apart = posterior.LogDensity(Eigen::Vector2d(0.84, 0.0));
    EXPECT_GT(alike, apart + 1.0) << ToString(model);
  }
}

TEST(WeakAnswersTest, UnsurePersonSaysAboutTheSameBelowTheThreshold) {
  const Eigen::Vector2d w(1.0, 0.0);
  Eigen::MatrixXd close(3, 2), clear(3, 2);
  close << 0.50, 3.0, 0.55, -1.0, 0.45, 0.0;  // rewards within 0.1
  clear << 0.1, 0.0, 0.9, 0.0, 0.4, 0.0;
  UnsureHuman person(std::make_unique<OptimalHuman>(w), w, 0.2, 7);
  EXPECT_EQ(person.Respond(close, AnswerModel::kPickBestWeak), Answer{kAboutTheSame});
  EXPECT_EQ(person.Respond(clear, AnswerModel::kPickBestWeak), Answer{1});
  EXPECT_EQ(person.Respond(clear, AnswerModel::kPickBest), Answer{1});
  EXPECT_EQ(person.Respond(clear, AnswerModel::kRanking), (Answer{1, 2, 0}));
  EXPECT_EQ(person.Respond(close.topRows(2), AnswerModel::kApproxPairWeak), Answer{kAboutTheSame});
  // Threshold 0 never hesitates.
  UnsureHuman sure(std::make_unique<OptimalHuman>(w), w, 0.0, 7);
  EXPECT_EQ(sure.Respond(close, AnswerModel::kPickBestWeak), Answer{1});
}

TEST(WeakAnswersTest, UnsurePersonForcedToChooseChoosesUniformly) {
  const Eigen::Vector2d w(1.0, 0.0);
  Eigen::MatrixXd close(3, 2);
  close << 0.50, 3.0, 0.55, -1.0, 0.45, 0.0;
  UnsureHuman person(std::make_unique<OptimalHuman>(w), w, 0.2, 11);
  std::map<Answer, int> picks, rankings;
  const int draws = 6000;
  for (int t = 0; t < draws; ++t) {
    ++picks[person.Respond(close, AnswerModel::kPickBest)];
    ++rankings[person.Respond(close, AnswerModel::kRanking)];
  }
  ASSERT_EQ(picks.size(), 3u);
  ASSERT_EQ(rankings.size(), 6u);
  // Fixed seed, so this is deterministic; the bound is ~6 standard deviations.
  for (const auto& [answer, count] : picks) EXPECT_NEAR(count, draws / 3.0, 220) << answer[0];
  for (const auto& [answer, count] : rankings) EXPECT_NEAR(count, draws / 6.0, 170);
  // Reproducible per seed.
  UnsureHuman a(std::make_unique<OptimalHuman>(w), w, 0.2, 5);
  UnsureHuman b(std::make_unique<OptimalHuman>(w), w, 0.2, 5);
  for (int t = 0; t < 20; ++t) {
    EXPECT_EQ(a.Respond(close, AnswerModel::kRanking), b.Respond(close, AnswerModel::kRanking));
  }
}

TEST(WeakAnswersTest, NoisyPersonSamplesTheWeakModel) {
  const Eigen::Vector2d w(0.6, 0.8);
  const double beta = 2.0;
  Eigen::MatrixXd options(3, 2);
  options << 0.2, 0.1, -0.3, 0.5, 0.6, -0.4;
  NoisyHuman person(w, beta, 3);
  const int draws = 30000;
  std::map<int, int> counts;
  for (int t = 0; t < draws; ++t) ++counts[person.Respond(options, AnswerModel::kPickBestWeak)[0]];
  const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kPickBestWeak, beta, options * w);
  ASSERT_EQ(counts.size(), 4u);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(counts[a] / double(draws), p[a], 0.015) << a;
  EXPECT_NEAR(counts[kAboutTheSame] / double(draws), p[3], 0.015);
}

TEST(WeakAnswersTest, UnsurePersonRefusesBadSettings) {
  const Eigen::Vector2d w(1.0, 0.0);
  EXPECT_NE(ErrorOf([&] { UnsureHuman(nullptr, w, 0.1, 0); }).find("needs a person"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              UnsureHuman(std::make_unique<OptimalHuman>(w), w, -0.1, 0);
            }).find("threshold must be finite and >= 0, got -0.1"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf([&] { UnsureHuman(std::make_unique<OptimalHuman>(w), w, NAN, 0); }).find("threshold"),
      std::string::npos);
}

}  // namespace
}  // namespace dempref
