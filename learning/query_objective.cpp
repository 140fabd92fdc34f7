#include "learning/query_objective.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

namespace dempref {
namespace {

// Doubles in the largest per-chunk buffer: keeps a chunk's working set in L1/L2.
constexpr Eigen::Index kChunkBudget = 32768;
constexpr Eigen::Index kMaxChunkRows = 512;
constexpr Eigen::Index kMinChunkRows = 8;

std::string ShapeText(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

}  // namespace

std::string ToString(ObjectiveKind kind) {
  switch (kind) {
    case ObjectiveKind::kVolumeRemoval:
      return "volume_removal";
    case ObjectiveKind::kInformationGain:
      return "information_gain";
  }
  return "unknown";
}

ObjectiveKind ObjectiveKindFromString(const std::string& text) {
  if (text == "volume_removal") return ObjectiveKind::kVolumeRemoval;
  if (text == "information_gain") return ObjectiveKind::kInformationGain;
  throw std::invalid_argument("unknown objective kind \"" + text +
                              "\" (expected volume_removal or information_gain)");
}

QueryObjective::QueryObjective(ObjectiveKind kind, AnswerModel model, double beta, int num_options,
                               const Eigen::MatrixXd* samples)
    : kind_(kind), model_(model), beta_(beta), num_options_(num_options), samples_(samples) {
  if (samples_ == nullptr) throw std::invalid_argument("QueryObjective: samples must not be null");
  if (samples_->rows() < 1 || samples_->cols() < 1) {
    throw std::invalid_argument("QueryObjective: samples are " +
                                ShapeText(samples_->rows(), samples_->cols()) +
                                ", need at least one sample of at least one feature");
  }
  if (!samples_->allFinite()) throw std::invalid_argument("QueryObjective: samples hold a non-finite value");
  if (!std::isfinite(beta_) || beta_ < 0.0) {
    throw std::invalid_argument("QueryObjective: beta must be finite and >= 0, got " +
                                std::to_string(beta_));
  }
  ValidateNumOptions(model_, num_options_, "QueryObjective");
  if (kind_ == ObjectiveKind::kInformationGain && model_ == AnswerModel::kApproxPair) {
    throw std::invalid_argument(
        "QueryObjective: information_gain needs a normalised answer model (pick_best or ranking); "
        "approx_pair's min(1, exp(·)) probabilities do not sum to 1");
  }
  answers_ = AllAnswers(model_, num_options_);
  if (model_ == AnswerModel::kApproxPair) return;

  std::map<unsigned, int> subset_index;
  auto index_of = [&](unsigned mask) {
    auto found = subset_index.find(mask);
    if (found != subset_index.end()) return found->second;
    const int index = static_cast<int>(subsets_.size());
    subsets_.push_back(mask);
    subset_index.emplace(mask, index);
    return index;
  };
  const unsigned all_options = (1u << num_options_) - 1u;
  steps_per_answer_ = model_ == AnswerModel::kRanking ? num_options_ - 1 : 1;
  for (const Answer& answer : answers_) {
    unsigned remaining = all_options;
    for (int k = 0; k < steps_per_answer_; ++k) {
      steps_.push_back({answer[k], index_of(remaining)});
      remaining &= ~(1u << answer[k]);
    }
  }
  subset_members_.resize(subsets_.size());
  subsets_of_item_.resize(num_options_);
  for (size_t m = 0; m < subsets_.size(); ++m) {
    for (int i = 0; i < num_options_; ++i) {
      if (subsets_[m] & (1u << i)) {
        subset_members_[m].push_back(i);
        subsets_of_item_[i].push_back(static_cast<int>(m));
      }
    }
  }
  const Eigen::Index widest =
      std::max<Eigen::Index>(static_cast<Eigen::Index>(answers_.size()), subsets_.size());
  chunk_rows_ = std::clamp(kChunkBudget / widest, kMinChunkRows, kMaxChunkRows);
}

int QueryObjective::feature_dim() const { return static_cast<int>(samples_->cols()); }

bool QueryObjective::ChunkIsSafe(ObjectiveWorkspace& ws, Eigen::Index begin,
                                 Eigen::Index rows) const {
  auto top = ws.max_rewards.head(rows);
  auto bottom = ws.answer_probability.head(rows);
  top = ws.rewards.col(0).segment(begin, rows);
  bottom = top;
  for (int i = 1; i < num_options_; ++i) {
    top = top.cwiseMax(ws.rewards.col(i).segment(begin, rows));
    bottom = bottom.cwiseMin(ws.rewards.col(i).segment(begin, rows));
  }
  if (force_exact_) return false;
  // NaN or infinite rewards fail this too and go to the exact path, which reports them.
  return (top - bottom).maxCoeff() <= kSafeSpread;
}

void QueryObjective::PrepareChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                                  bool need_logs) const {
  const auto top = ws.max_rewards.head(rows).array();
  for (int i = 0; i < num_options_; ++i) {
    ws.exp_rewards.col(i).head(rows).array() =
        (ws.rewards.col(i).segment(begin, rows).array() - top).exp();
  }
  for (size_t m = 0; m < subsets_.size(); ++m) {
    const std::vector<int>& members = subset_members_[m];
    auto sum = ws.inverse_sums.col(m).head(rows).array();
    sum = ws.exp_rewards.col(members[0]).head(rows).array();
    for (size_t j = 1; j < members.size(); ++j) sum += ws.exp_rewards.col(members[j]).head(rows).array();
    // Every subset holds at least one option, and each exp ≥ exp(−kSafeSpread): no zero sums here.
    if (need_logs) ws.log_sums.col(m).head(rows).array() = sum.log();
    sum = sum.inverse();
  }
}

void QueryObjective::SampleLogSums(ObjectiveWorkspace& ws, Eigen::Index sample) const {
  for (size_t m = 0; m < subsets_.size(); ++m) {
    double top = -std::numeric_limits<double>::infinity();
    for (int i : subset_members_[m]) top = std::max(top, ws.rewards(sample, i));
    if (!std::isfinite(top)) {
      throw std::invalid_argument("QueryObjective::Evaluate: reward of sample " +
                                  std::to_string(sample) +
                                  " is not finite (options or beta too large)");
    }
    double sum = 0.0;
    for (int i : subset_members_[m]) sum += std::exp(ws.rewards(sample, i) - top);
    ws.sample_log_sums[m] = top + std::log(sum);
  }
}

double QueryObjective::SampleLogProbability(const ObjectiveWorkspace& ws, Eigen::Index sample,
                                            int answer) const {
  const Step* step = &steps_[static_cast<size_t>(answer) * steps_per_answer_];
  double log_p = 0.0;
  for (int k = 0; k < steps_per_answer_; ++k) {
    log_p += ws.rewards(sample, step[k].item) - ws.sample_log_sums[step[k].subset];
  }
  return log_p;
}

void QueryObjective::AccumulateChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                                     double* sum_p_log_p) const {
  const bool need_logs = sum_p_log_p != nullptr;
  const int num_answers = static_cast<int>(answers_.size());
  if (ChunkIsSafe(ws, begin, rows)) {
    PrepareChunk(ws, begin, rows, need_logs);
    const auto top = ws.max_rewards.head(rows).array();
    for (int a = 0; a < num_answers; ++a) {
      const Step* step = &steps_[static_cast<size_t>(a) * steps_per_answer_];
      auto p = ws.probabilities.col(a).head(rows).array();
      // Factor by factor (each ≤ 1) so that nothing overflows on the way.
      p = ws.exp_rewards.col(step[0].item).head(rows).array() *
          ws.inverse_sums.col(step[0].subset).head(rows).array();
      for (int k = 1; k < steps_per_answer_; ++k) {
        p *= ws.exp_rewards.col(step[k].item).head(rows).array() *
             ws.inverse_sums.col(step[k].subset).head(rows).array();
      }
      ws.mean_probabilities[a] += p.sum();
      if (need_logs) {
        auto log_p = ws.answer_log_probability.head(rows).array();
        log_p = ws.rewards.col(step[0].item).segment(begin, rows).array() - top -
                ws.log_sums.col(step[0].subset).head(rows).array();
        for (int k = 1; k < steps_per_answer_; ++k) {
          log_p += ws.rewards.col(step[k].item).segment(begin, rows).array() - top -
                   ws.log_sums.col(step[k].subset).head(rows).array();
        }
        *sum_p_log_p += (p * log_p).sum();
      }
    }
    return;
  }
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index sample = begin + r;
    SampleLogSums(ws, sample);
    for (int a = 0; a < num_answers; ++a) {
      const double log_p = SampleLogProbability(ws, sample, a);
      const double p = std::exp(log_p);
      ws.probabilities(r, a) = p;
      ws.mean_probabilities[a] += p;
      if (need_logs) *sum_p_log_p += p * log_p;
    }
  }
}

void QueryObjective::GradientChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                                   int best_answer) const {
  // d_rewards(s, i) = Σ_a c_a ∂P(a|s)/∂r_i with c_a = 1 for the volume-removal answer and
  // c_a = log P(a|s) − log P̄(a) for information gain; ∂P(a)/∂r_i = P(a) Σ_k ([i = item_k] −
  // [i ∈ subset_k] e_i / Σ_{subset_k} e), collected per item and per subset.
  const bool information_gain = best_answer < 0;
  const int first = information_gain ? 0 : best_answer;
  const int last = information_gain ? static_cast<int>(answers_.size()) - 1 : best_answer;
  if (ChunkIsSafe(ws, begin, rows)) {
    PrepareChunk(ws, begin, rows, information_gain);
    const auto top = ws.max_rewards.head(rows).array();
    ws.item_weights.topRows(rows).setZero();
    ws.subset_weights.topRows(rows).setZero();
    for (int a = first; a <= last; ++a) {
      if (information_gain && !(ws.mean_probabilities[a] > 0.0)) continue;
      const Step* step = &steps_[static_cast<size_t>(a) * steps_per_answer_];
      auto weight = ws.answer_probability.head(rows).array();
      weight = ws.exp_rewards.col(step[0].item).head(rows).array() *
               ws.inverse_sums.col(step[0].subset).head(rows).array();
      for (int k = 1; k < steps_per_answer_; ++k) {
        weight *= ws.exp_rewards.col(step[k].item).head(rows).array() *
                  ws.inverse_sums.col(step[k].subset).head(rows).array();
      }
      if (information_gain) {
        auto log_p = ws.answer_log_probability.head(rows).array();
        log_p = ws.rewards.col(step[0].item).segment(begin, rows).array() - top -
                ws.log_sums.col(step[0].subset).head(rows).array();
        for (int k = 1; k < steps_per_answer_; ++k) {
          log_p += ws.rewards.col(step[k].item).segment(begin, rows).array() - top -
                   ws.log_sums.col(step[k].subset).head(rows).array();
        }
        weight *= log_p - ws.log_mean_probabilities[a];
      }
      for (int k = 0; k < steps_per_answer_; ++k) {
        ws.item_weights.col(step[k].item).head(rows).array() += weight;
        ws.subset_weights.col(step[k].subset).head(rows).array() += weight;
      }
    }
    auto through_subsets = ws.answer_log_probability.head(rows).array();
    for (int i = 0; i < num_options_; ++i) {
      const std::vector<int>& subsets = subsets_of_item_[i];
      through_subsets = ws.subset_weights.col(subsets[0]).head(rows).array() *
                        ws.inverse_sums.col(subsets[0]).head(rows).array();
      for (size_t j = 1; j < subsets.size(); ++j) {
        through_subsets += ws.subset_weights.col(subsets[j]).head(rows).array() *
                           ws.inverse_sums.col(subsets[j]).head(rows).array();
      }
      ws.d_rewards.col(i).segment(begin, rows).array() =
          ws.item_weights.col(i).head(rows).array() -
          ws.exp_rewards.col(i).head(rows).array() * through_subsets;
    }
    return;
  }
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index sample = begin + r;
    SampleLogSums(ws, sample);
    ws.sample_item_weights.setZero();
    ws.sample_subset_weights.setZero();
    for (int a = first; a <= last; ++a) {
      if (information_gain && !(ws.mean_probabilities[a] > 0.0)) continue;
      const double log_p = SampleLogProbability(ws, sample, a);
      double weight = std::exp(log_p);
      if (information_gain) weight *= log_p - ws.log_mean_probabilities[a];
      const Step* step = &steps_[static_cast<size_t>(a) * steps_per_answer_];
      for (int k = 0; k < steps_per_answer_; ++k) {
        ws.sample_item_weights[step[k].item] += weight;
        ws.sample_subset_weights[step[k].subset] += weight;
      }
    }
    for (int i = 0; i < num_options_; ++i) {
      double through_subsets = 0.0;
      for (int m : subsets_of_item_[i]) {
        through_subsets += ws.sample_subset_weights[m] *
                           std::exp(ws.rewards(sample, i) - ws.sample_log_sums[m]);
      }
      ws.d_rewards(sample, i) = ws.sample_item_weights[i] - through_subsets;
    }
  }
}

double QueryObjective::EvaluateApproxPair(ObjectiveWorkspace& ws, Eigen::MatrixXd* gradient) const {
  const Eigen::MatrixXd& samples = *samples_;
  const double count = static_cast<double>(samples.rows());
  const auto difference = (ws.rewards.col(0) - ws.rewards.col(1)).array();
  // P(pick 0 | w) = min(1, exp(β(r_0 − r_1))), P(pick 1 | w) = min(1, exp(β(r_1 − r_0))).
  ws.mean_probabilities.resize(2);
  ws.mean_probabilities[0] = difference.min(0.0).exp().sum() / count;
  ws.mean_probabilities[1] = (-difference).min(0.0).exp().sum() / count;
  const int best = ws.mean_probabilities[1] > ws.mean_probabilities[0] ? 1 : 0;
  const double value = 1.0 - ws.mean_probabilities[best];
  if (gradient != nullptr) {
    ws.d_rewards.resize(samples.rows(), 2);
    // The flat side (P = 1) has zero derivative, the exponential side its own value.
    const int other = 1 - best;
    const double sign = best == 0 ? 1.0 : -1.0;
    const auto toward_best = sign * difference;
    ws.d_rewards.col(best).array() = (toward_best < 0.0).select(toward_best.exp(), 0.0);
    ws.d_rewards.col(other) = -ws.d_rewards.col(best);
    gradient->resize(num_options_, samples.cols());
    gradient->noalias() = ws.d_rewards.transpose() * samples;
    *gradient *= -beta_ / count;
  }
  return value;
}

double QueryObjective::Evaluate(const Eigen::Ref<const Eigen::MatrixXd>& options,
                                ObjectiveWorkspace& ws, Eigen::MatrixXd* gradient) const {
  const Eigen::MatrixXd& samples = *samples_;
  if (options.rows() != num_options_ || options.cols() != samples.cols()) {
    throw std::invalid_argument("QueryObjective::Evaluate: options are " +
                                ShapeText(options.rows(), options.cols()) + ", expected " +
                                ShapeText(num_options_, samples.cols()) +
                                " (one row of features per option)");
  }
  if (!options.allFinite()) {
    throw std::invalid_argument("QueryObjective::Evaluate: options hold a non-finite value");
  }
  const Eigen::Index num_samples = samples.rows();
  ws.rewards.resize(num_samples, num_options_);
  ws.rewards.noalias() = samples * options.transpose();
  ws.rewards *= beta_;
  if (model_ == AnswerModel::kApproxPair) return EvaluateApproxPair(ws, gradient);

  const Eigen::Index num_answers = static_cast<Eigen::Index>(answers_.size());
  const Eigen::Index num_subsets = static_cast<Eigen::Index>(subsets_.size());
  const Eigen::Index chunk = chunk_rows_;
  const bool information_gain = kind_ == ObjectiveKind::kInformationGain;
  ws.probabilities.resize(chunk, num_answers);
  ws.exp_rewards.resize(chunk, num_options_);
  ws.inverse_sums.resize(chunk, num_subsets);
  ws.log_sums.resize(chunk, num_subsets);
  ws.item_weights.resize(chunk, num_options_);
  ws.subset_weights.resize(chunk, num_subsets);
  ws.max_rewards.resize(chunk);
  ws.answer_probability.resize(chunk);
  ws.answer_log_probability.resize(chunk);
  ws.mean_probabilities.setZero(num_answers);
  ws.log_mean_probabilities.setZero(num_answers);
  ws.sample_log_sums.resize(num_subsets);
  ws.sample_item_weights.resize(num_options_);
  ws.sample_subset_weights.resize(num_subsets);

  double sum_p_log_p = 0.0;
  for (Eigen::Index begin = 0; begin < num_samples; begin += chunk) {
    AccumulateChunk(ws, begin, std::min(chunk, num_samples - begin),
                    information_gain ? &sum_p_log_p : nullptr);
  }
  const double count = static_cast<double>(num_samples);
  ws.mean_probabilities /= count;

  int best = -1;
  double value = 0.0;
  if (information_gain) {
    // I = H(P̄) − (1/S) Σ_s H(P(·|s)).
    double entropy = 0.0;
    for (Eigen::Index a = 0; a < num_answers; ++a) {
      const double p = ws.mean_probabilities[a];
      ws.log_mean_probabilities[a] = p > 0.0 ? std::log(p) : 0.0;
      entropy -= p > 0.0 ? p * ws.log_mean_probabilities[a] : 0.0;
    }
    value = entropy + sum_p_log_p / count;
  } else {
    // The first answer with the largest mean probability removes the least volume.
    best = 0;
    for (Eigen::Index a = 1; a < num_answers; ++a) {
      if (ws.mean_probabilities[a] > ws.mean_probabilities[best]) best = static_cast<int>(a);
    }
    value = 1.0 - ws.mean_probabilities[best];
  }

  if (gradient != nullptr) {
    ws.d_rewards.resize(num_samples, num_options_);
    for (Eigen::Index begin = 0; begin < num_samples; begin += chunk) {
      GradientChunk(ws, begin, std::min(chunk, num_samples - begin), best);
    }
    gradient->resize(num_options_, samples.cols());
    gradient->noalias() = ws.d_rewards.transpose() * samples;
    *gradient *= (information_gain ? beta_ : -beta_) / count;
  }
  return value;
}

}  // namespace dempref
