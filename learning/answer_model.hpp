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
  // Weak answers (docs/weak_answers.md): the same picks, or "about the same" (kAboutTheSame).
  kPickBestWeak,  // Davidson–Luce: softmax over the n options and a tie of weight ν·geomean
  kApproxPairWeak,  // n = 2: kApproxPair's picks, Davidson's tie probability ν / (2cosh(βΔ/2) + ν)
};

// The index a weak answer holds for "about the same": Answer{kAboutTheSame}.
constexpr int kAboutTheSame = -1;
// Davidson's tie parameter ν: at equal rewards "about the same" is as likely as any one pick.
constexpr double kAboutTheSameWeight = 1.0;

// True for the models that accept kAboutTheSame (kPickBestWeak, kApproxPairWeak).
bool AllowsAboutTheSame(AnswerModel model);
// The single-pick model the picks of a weak model follow (kPickBest, kApproxPair); others as given.
AnswerModel StrictModel(AnswerModel model);

std::string ToString(AnswerModel model);
// Throws std::invalid_argument naming the text when it is not "pick_best", "ranking" or
// "approx_pair".
AnswerModel AnswerModelFromString(const std::string& text);

// An answer: the option indices the person gave, best first. Pick-best and approx-pair answers hold
// one index; ranking answers hold a permutation of 0..n-1; a weak answer may hold kAboutTheSame.
using Answer = std::vector<int>;

// An answer as every log line, terminal and CSV file writes it: the 0-based indices, best first,
// between separators ("2 0 1"; the CSV uses ';' because ',' separates its columns); "same" for
// kAboutTheSame.
std::string FormatAnswer(const Answer& answer, char separator = ' ');

// Largest n for which AllAnswers enumerates rankings (8! = 40,320 answers).
constexpr int kMaxRankingOptions = 8;

// Every answer the model allows for n options: the n! rankings (lexicographic order) for kRanking,
// the n single picks for kPickBest and kApproxPair, then {kAboutTheSame} for the weak models.
// Throws std::invalid_argument when n < 2, when kApproxPair has n != 2, or when kRanking has n >
// kMaxRankingOptions.
std::vector<Answer> AllAnswers(AnswerModel model, int num_options);

// Throws std::invalid_argument when the model cannot ask a query of n options (n < 2; approx pair
// and approx_pair_weak need n == 2). `where` prefixes the message.
void ValidateNumOptions(AnswerModel model, int num_options, const std::string& where = "");

// Throws std::invalid_argument saying what is wrong when `answer` is not valid for the model and n
// (kAboutTheSame for a model that does not allow it is refused by name).
void ValidateAnswer(AnswerModel model, int num_options, const Answer& answer);

// log P("about the same") of an approx_pair_weak query, d = β (r_0 − r_1): Davidson's
// log(ν / (2 cosh(d/2) + ν)), stable for any finite d.
double ApproxPairTieLogProbability(double scaled_difference);

// log P(answer | w) with rewards r_i = w·Φ_i; `options` holds one option per row (n x F).
double AnswerLogLikelihood(AnswerModel model, double beta,
                           const Eigen::Ref<const Eigen::VectorXd>& w,
                           const Eigen::Ref<const Eigen::MatrixXd>& options, const Answer& answer);

// log P(answer | rewards) for given rewards (size n), the core of the above.
double AnswerLogLikelihoodFromRewards(AnswerModel model, double beta,
                                      const Eigen::Ref<const Eigen::VectorXd>& rewards,
                                      const Answer& answer);

// P(a | rewards) for every answer a of AllAnswers(model, n), in that order. For the normalised
// models (kPickBest, kRanking, kPickBestWeak) the entries sum to 1; the approx-pair ones do not.
Eigen::VectorXd AnswerProbabilities(AnswerModel model, double beta,
                                    const Eigen::Ref<const Eigen::VectorXd>& rewards);

}  // namespace dempref
