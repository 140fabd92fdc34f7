#pragma once
// How a person's answer to a query relates to the reward weights w (paper §IV): the probability of
// an answer given w and the options' features, for the three update models.

#include <Eigen/Core>
#include <string>
#include <vector>

namespace dempref {

enum class AnswerModel {
  kPickBest,    // the person names the best option; exact softmax over all n options
  kRanking,     // the person ranks all n options; exact Plackett–Luce
  kApproxPair,  // n = 2, pick the better; the paper's min(1, exp(β w·(Φ_best − Φ_other)))
};

std::string ToString(AnswerModel model);
// Throws std::invalid_argument naming the text when it is not "pick_best", "ranking" or
// "approx_pair".
AnswerModel AnswerModelFromString(const std::string& text);

// An answer: the option indices the person gave, best first. Pick-best and approx-pair answers hold
// one index; ranking answers hold a permutation of 0..n-1.
using Answer = std::vector<int>;

// An answer as every log line, terminal and CSV file writes it: the 0-based indices, best first,
// between separators ("2 0 1"; the CSV uses ';' because ',' separates its columns).
std::string FormatAnswer(const Answer& answer, char separator = ' ');

// Largest n for which AllAnswers enumerates rankings (8! = 40,320 answers).
constexpr int kMaxRankingOptions = 8;

// Every answer the model allows for n options: the n! rankings (lexicographic order) for kRanking,
// the n single picks for kPickBest and kApproxPair. Throws std::invalid_argument when n < 2, when
// kApproxPair has n != 2, or when kRanking has n > kMaxRankingOptions.
std::vector<Answer> AllAnswers(AnswerModel model, int num_options);

// Throws std::invalid_argument when the model cannot ask a query of n options (n < 2; approx pair
// needs n == 2). `where` prefixes the message.
void ValidateNumOptions(AnswerModel model, int num_options, const std::string& where = "");

// Throws std::invalid_argument saying what is wrong when `answer` is not valid for the model and n.
void ValidateAnswer(AnswerModel model, int num_options, const Answer& answer);

// log P(answer | w) with rewards r_i = w·Φ_i; `options` holds one option per row (n x F).
double AnswerLogLikelihood(AnswerModel model, double beta,
                           const Eigen::Ref<const Eigen::VectorXd>& w,
                           const Eigen::Ref<const Eigen::MatrixXd>& options, const Answer& answer);

// log P(answer | rewards) for given rewards (size n), the core of the above.
double AnswerLogLikelihoodFromRewards(AnswerModel model, double beta,
                                      const Eigen::Ref<const Eigen::VectorXd>& rewards,
                                      const Answer& answer);

// P(a | rewards) for every answer a of AllAnswers(model, n), in that order. For the normalised
// models (kPickBest, kRanking) the entries sum to 1; the approx-pair entries min(1, ·) do not.
Eigen::VectorXd AnswerProbabilities(AnswerModel model, double beta,
                                    const Eigen::Ref<const Eigen::VectorXd>& rewards);

}  // namespace dempref
