#include "learning/answer_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace dempref {
namespace {

std::string Prefix(const std::string& where) { return where.empty() ? "" : where + ": "; }

std::string AnswerText(const Answer& answer) {
  std::string text = "(";
  for (size_t i = 0; i < answer.size(); ++i) {
    if (i > 0) text += ", ";
    text += std::to_string(answer[i]);
  }
  return text + ")";
}

// log(exp(a) + exp(b)) without overflow; -inf inputs are fine.
double LogAddExp(double a, double b) {
  const double hi = std::max(a, b);
  if (hi == -std::numeric_limits<double>::infinity()) return hi;
  return hi + std::log1p(std::exp(std::min(a, b) - hi));
}

void CheckBeta(double beta) {
  if (!std::isfinite(beta)) {
    throw std::invalid_argument("answer model: beta must be finite, got " + std::to_string(beta));
  }
}

}  // namespace

std::string FormatAnswer(const Answer& answer, char separator) {
  std::string text;
  for (std::size_t i = 0; i < answer.size(); ++i) {
    if (i > 0) text += separator;
    text += answer[i] == kAboutTheSame ? "same" : std::to_string(answer[i]);
  }
  return text;
}

std::string ToString(AnswerModel model) {
  switch (model) {
    case AnswerModel::kPickBest:
      return "pick_best";
    case AnswerModel::kRanking:
      return "ranking";
    case AnswerModel::kApproxPair:
      return "approx_pair";
    case AnswerModel::kPickBestWeak:
      return "pick_best_weak";
    case AnswerModel::kApproxPairWeak:
      return "approx_pair_weak";
  }
  return "unknown";
}

bool AllowsAboutTheSame(AnswerModel model) {
  return model == AnswerModel::kPickBestWeak || model == AnswerModel::kApproxPairWeak;
}

AnswerModel StrictModel(AnswerModel model) {
  if (model == AnswerModel::kPickBestWeak) return AnswerModel::kPickBest;
  if (model == AnswerModel::kApproxPairWeak) return AnswerModel::kApproxPair;
  return model;
}

double ApproxPairTieLogProbability(double scaled_difference) {
  // 2 cosh(d/2) + ν = e^{|d|/2} (1 + e^{−|d|} + ν e^{−|d|/2}).
  const double half = 0.5 * std::abs(scaled_difference);
  return std::log(kAboutTheSameWeight) - half -
         std::log1p(std::exp(-2.0 * half) + kAboutTheSameWeight * std::exp(-half));
}

AnswerModel AnswerModelFromString(const std::string& text) {
  if (text == "pick_best") return AnswerModel::kPickBest;
  if (text == "ranking") return AnswerModel::kRanking;
  if (text == "approx_pair") return AnswerModel::kApproxPair;
  if (text == "pick_best_weak") return AnswerModel::kPickBestWeak;
  if (text == "approx_pair_weak") return AnswerModel::kApproxPairWeak;
  throw std::invalid_argument(
      "unknown answer model \"" + text +
      "\" (expected pick_best, ranking, approx_pair, pick_best_weak or approx_pair_weak)");
}

void ValidateNumOptions(AnswerModel model, int num_options, const std::string& where) {
  if (num_options < 2) {
    throw std::invalid_argument(Prefix(where) + "a query needs at least 2 options, got " +
                                std::to_string(num_options));
  }
  if (StrictModel(model) == AnswerModel::kApproxPair && num_options != 2) {
    throw std::invalid_argument(Prefix(where) + "the " + ToString(model) +
                                " model needs exactly 2 options, got " +
                                std::to_string(num_options));
  }
}

std::vector<Answer> AllAnswers(AnswerModel model, int num_options) {
  ValidateNumOptions(model, num_options, "AllAnswers");
  std::vector<Answer> answers;
  if (model != AnswerModel::kRanking) {
    for (int i = 0; i < num_options; ++i) answers.push_back({i});
    if (AllowsAboutTheSame(model)) answers.push_back({kAboutTheSame});
    return answers;
  }
  if (num_options > kMaxRankingOptions) {
    throw std::invalid_argument("AllAnswers: ranking " + std::to_string(num_options) +
                                " options has too many answers (at most " +
                                std::to_string(kMaxRankingOptions) + " options)");
  }
  Answer ranking(num_options);
  std::iota(ranking.begin(), ranking.end(), 0);
  do {
    answers.push_back(ranking);
  } while (std::next_permutation(ranking.begin(), ranking.end()));
  return answers;
}

void ValidateAnswer(AnswerModel model, int num_options, const Answer& answer) {
  ValidateNumOptions(model, num_options, "answer " + AnswerText(answer));
  const size_t expected = model == AnswerModel::kRanking ? static_cast<size_t>(num_options) : 1;
  if (answer.empty() && expected == 1) {
    throw std::invalid_argument(
        "answer (): a " + ToString(model) + " answer holds one index" +
        (AllowsAboutTheSame(model) ? " (or -1 for \"about the same\")" : "") + ", got none");
  }
  if (answer.size() != expected) {
    throw std::invalid_argument("answer " + AnswerText(answer) + ": a " + ToString(model) +
                                " answer for " + std::to_string(num_options) +
                                " options must hold " + std::to_string(expected) +
                                " index(es), got " + std::to_string(answer.size()));
  }
  if (answer[0] == kAboutTheSame) {
    if (AllowsAboutTheSame(model)) return;
    throw std::invalid_argument("answer " + AnswerText(answer) + ": \"about the same\" (index " +
                                std::to_string(kAboutTheSame) + ") is not an answer of the " +
                                ToString(model) +
                                " model (only pick_best_weak and approx_pair_weak allow it)");
  }
  std::vector<int> seen_at(num_options, -1);
  for (size_t k = 0; k < answer.size(); ++k) {
    const int index = answer[k];
    if (index < 0 || index >= num_options) {
      throw std::invalid_argument("answer " + AnswerText(answer) + ": index " +
                                  std::to_string(index) + " at position " + std::to_string(k) +
                                  " is out of range [0, " + std::to_string(num_options) + ")");
    }
    if (seen_at[index] >= 0) {
      throw std::invalid_argument("answer " + AnswerText(answer) + ": duplicate index " +
                                  std::to_string(index) + " at positions " +
                                  std::to_string(seen_at[index]) + " and " + std::to_string(k));
    }
    seen_at[index] = static_cast<int>(k);
  }
}

double AnswerLogLikelihoodFromRewards(AnswerModel model, double beta,
                                      const Eigen::Ref<const Eigen::VectorXd>& rewards,
                                      const Answer& answer) {
  CheckBeta(beta);
  const int n = static_cast<int>(rewards.size());
  ValidateAnswer(model, n, answer);
  switch (model) {
    case AnswerModel::kApproxPair: {
      const int best = answer[0];
      return std::min(0.0, beta * (rewards[best] - rewards[1 - best]));
    }
    case AnswerModel::kPickBest: {
      const Eigen::ArrayXd scaled = beta * rewards.array();
      const double top = scaled.maxCoeff();
      return scaled[answer[0]] - top - std::log((scaled - top).exp().sum());
    }
    case AnswerModel::kPickBestWeak: {
      // The tie is one more choice, of logit log ν + β mean(r) (Davidson–Luce's tie of all n).
      Eigen::ArrayXd scaled(n + 1);
      scaled.head(n) = beta * rewards.array();
      scaled[n] = std::log(kAboutTheSameWeight) + beta * rewards.mean();
      const double top = scaled.maxCoeff();
      const int chosen = answer[0] == kAboutTheSame ? n : answer[0];
      return scaled[chosen] - top - std::log((scaled - top).exp().sum());
    }
    case AnswerModel::kApproxPairWeak: {
      if (answer[0] == kAboutTheSame)
        return ApproxPairTieLogProbability(beta * (rewards[0] - rewards[1]));
      const int best = answer[0];
      return std::min(0.0, beta * (rewards[best] - rewards[1 - best]));
    }
    case AnswerModel::kRanking: {
      // Backwards over the ranking: tail_lse = log Σ_{l≥k} exp(β r_σ(l)), one stable step at a
      // time.
      double tail_lse = beta * rewards[answer[n - 1]];
      double log_likelihood = 0.0;
      for (int k = n - 2; k >= 0; --k) {
        const double scaled = beta * rewards[answer[k]];
        tail_lse = LogAddExp(scaled, tail_lse);
        log_likelihood += scaled - tail_lse;
      }
      return log_likelihood;
    }
  }
  return 0.0;
}

double AnswerLogLikelihood(AnswerModel model, double beta,
                           const Eigen::Ref<const Eigen::VectorXd>& w,
                           const Eigen::Ref<const Eigen::MatrixXd>& options, const Answer& answer) {
  if (options.cols() != w.size()) {
    throw std::invalid_argument("AnswerLogLikelihood: options have " +
                                std::to_string(options.cols()) + " features but w has " +
                                std::to_string(w.size()));
  }
  const Eigen::VectorXd rewards = options * w;
  return AnswerLogLikelihoodFromRewards(model, beta, rewards, answer);
}

Eigen::VectorXd AnswerProbabilities(AnswerModel model, double beta,
                                    const Eigen::Ref<const Eigen::VectorXd>& rewards) {
  const std::vector<Answer> answers = AllAnswers(model, static_cast<int>(rewards.size()));
  Eigen::VectorXd probabilities(answers.size());
  for (size_t a = 0; a < answers.size(); ++a) {
    probabilities[a] = std::exp(AnswerLogLikelihoodFromRewards(model, beta, rewards, answers[a]));
  }
  return probabilities;
}

}  // namespace dempref
