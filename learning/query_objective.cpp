#include "learning/query_objective.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

#include "learning/vector_math.hpp"

namespace dempref {
namespace {

// Doubles in the largest per-chunk buffer: keeps a chunk's working set in L1/L2.
constexpr Eigen::Index kChunkBudget = 32768;
constexpr Eigen::Index kMaxChunkRows = 512;
constexpr Eigen::Index kMinChunkRows = 8;
// Rewards beyond this are refused: exp and sums of them must stay finite on the exact path too.
constexpr double kMaxReward = 1e300;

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
  if (!samples_->allFinite())
    throw std::invalid_argument("QueryObjective: samples hold a non-finite value");
  max_sample_norm_ = samples_->rowwise().norm().maxCoeff();
  if (!std::isfinite(beta_) || beta_ < 0.0) {
    throw std::invalid_argument("QueryObjective: beta must be finite and >= 0, got " +
                                std::to_string(beta_));
  }
  ValidateNumOptions(model_, num_options_, "QueryObjective");
  if (kind_ == ObjectiveKind::kInformationGain && StrictModel(model_) == AnswerModel::kApproxPair) {
    throw std::invalid_argument(
        "QueryObjective: information_gain needs a normalised answer model "
        "(pick_best, pick_best_weak or ranking); " +
        ToString(model_) + "'s min(1, exp(·)) probabilities do not sum to 1");
  }
  answers_ = AllAnswers(model_, num_options_);
  chunk_rows_ = kMaxChunkRows;
  num_columns_ = num_options_;
  if (StrictModel(model_) == AnswerModel::kApproxPair) return;
  // A weak pick-best query is a pick-best query over n + 1 choices: the tie is a pseudo-option
  // whose features are the options' mean and whose reward carries log ν.
  const bool weak = model_ == AnswerModel::kPickBestWeak;
  num_columns_ = weak ? num_options_ + 1 : num_options_;
  column_bias_ = Eigen::VectorXd::Zero(num_columns_);
  if (weak) column_bias_[num_options_] = std::log(kAboutTheSameWeight);

  std::map<unsigned, int> subset_index;
  auto index_of = [&](unsigned mask) {
    auto found = subset_index.find(mask);
    if (found != subset_index.end()) return found->second;
    const int index = static_cast<int>(subsets_.size());
    subsets_.push_back(mask);
    subset_index.emplace(mask, index);
    return index;
  };
  const unsigned all_options = (1u << num_columns_) - 1u;
  steps_per_answer_ = model_ == AnswerModel::kRanking ? num_columns_ - 1 : 1;
  for (const Answer& answer : answers_) {
    unsigned remaining = all_options;
    for (int k = 0; k < steps_per_answer_; ++k) {
      const int item = answer[k] == kAboutTheSame ? num_options_ : answer[k];
      steps_.push_back({item, index_of(remaining)});
      remaining &= ~(1u << item);
    }
  }
  subset_members_.resize(subsets_.size());
  subsets_of_item_.resize(num_columns_);
  for (size_t m = 0; m < subsets_.size(); ++m) {
    for (int i = 0; i < num_columns_; ++i) {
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

bool QueryObjective::ChunkIsSafe(const ObjectiveWorkspace& ws, Eigen::Index begin,
                                 Eigen::Index rows) const {
  if (force_exact_) return false;
  const auto reference = ws.rewards.col(0).segment(begin, rows).array();
  for (int i = 1; i < num_columns_; ++i) {
    // Written so that a NaN fails the test.
    if (!((ws.rewards.col(i).segment(begin, rows).array() - reference).abs().maxCoeff() <=
          kSafeSpread)) {
      return false;
    }
  }
  return true;
}

void QueryObjective::PrepareChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                                  Eigen::Index offset, bool need_logs) const {
  // Relative to option 0 (saves one exp per sample); |r_i − r_0| <= kSafeSpread keeps every sum
  // within [exp(−600), n exp(600)] and every factor e_i / sum <= 1.
  ws.exp_rewards.col(0).segment(offset, rows).setOnes();
  const auto reference = ws.rewards.col(0).segment(begin, rows).array();
  for (int i = 1; i < num_columns_; ++i) {
    auto e = ws.exp_rewards.col(i).segment(offset, rows);
    e.array() = ws.rewards.col(i).segment(begin, rows).array() - reference;
    vector_math::ExpInPlace(e.data(), rows);
  }
  for (size_t m = 0; m < subsets_.size(); ++m) {
    const std::vector<int>& members = subset_members_[m];
    auto sum = ws.inverse_sums.col(m).segment(offset, rows);
    sum = ws.exp_rewards.col(members[0]).segment(offset, rows);
    for (size_t j = 1; j < members.size(); ++j)
      sum += ws.exp_rewards.col(members[j]).segment(offset, rows);
    if (need_logs) {
      auto log_sum = ws.log_sums.col(m).segment(offset, rows);
      log_sum = sum;
      vector_math::LogInPlace(log_sum.data(), rows);
    }
    sum.array() = sum.array().inverse();
  }
}

void QueryObjective::SampleLogSums(ObjectiveWorkspace& ws, Eigen::Index sample) const {
  for (size_t m = 0; m < subsets_.size(); ++m) {
    double top = -std::numeric_limits<double>::infinity();
    for (int i : subset_members_[m]) top = std::max(top, ws.rewards(sample, i));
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
                                     Eigen::Index offset, double* sum_p_log_p) const {
  const int num_answers = static_cast<int>(answers_.size());
  const auto reference = ws.rewards.col(0).segment(begin, rows).array();
  for (int a = 0; a < num_answers; ++a) {
    const Step* step = &steps_[static_cast<size_t>(a) * steps_per_answer_];
    auto p = ws.probabilities.col(a).head(rows).array();
    // Factor by factor (each <= 1) so that nothing overflows on the way.
    p = ws.exp_rewards.col(step[0].item).segment(offset, rows).array() *
        ws.inverse_sums.col(step[0].subset).segment(offset, rows).array();
    for (int k = 1; k < steps_per_answer_; ++k) {
      p *= ws.exp_rewards.col(step[k].item).segment(offset, rows).array() *
           ws.inverse_sums.col(step[k].subset).segment(offset, rows).array();
    }
    ws.mean_probabilities[a] += p.sum();
    if (sum_p_log_p != nullptr) {
      // log P = Σ_k (r_item − r_0) − log Σ_subset e.
      auto log_p = ws.answer_log_probability.head(rows).array();
      log_p = ws.rewards.col(step[0].item).segment(begin, rows).array() - reference -
              ws.log_sums.col(step[0].subset).segment(offset, rows).array();
      for (int k = 1; k < steps_per_answer_; ++k) {
        log_p += ws.rewards.col(step[k].item).segment(begin, rows).array() - reference -
                 ws.log_sums.col(step[k].subset).segment(offset, rows).array();
      }
      *sum_p_log_p += (p * log_p).sum();
    }
  }
}

void QueryObjective::AccumulateChunkExact(ObjectiveWorkspace& ws, Eigen::Index begin,
                                          Eigen::Index rows, double* sum_p_log_p) const {
  const int num_answers = static_cast<int>(answers_.size());
  for (Eigen::Index r = 0; r < rows; ++r) {
    const Eigen::Index sample = begin + r;
    SampleLogSums(ws, sample);
    for (int a = 0; a < num_answers; ++a) {
      const double log_p = SampleLogProbability(ws, sample, a);
      const double p = std::exp(log_p);
      ws.probabilities(r, a) = p;
      ws.mean_probabilities[a] += p;
      if (sum_p_log_p != nullptr) *sum_p_log_p += p * log_p;
    }
  }
}

// d_rewards(s, i) = Σ_a c_a ∂P(a|s)/∂r_i with c_a = 1 for the volume-removal answer and
// c_a = log P(a|s) − log P̄(a) for information gain. ∂P(a)/∂r_i = P(a) Σ_k ([i = item_k] −
// [i ∈ subset_k] e_i / Σ_{subset_k} e), so the weights w_a = c_a P(a) are collected per item and
// per subset, and each option then needs one pass over the subsets that hold it.
void QueryObjective::GradientChunk(ObjectiveWorkspace& ws, Eigen::Index begin, Eigen::Index rows,
                                   Eigen::Index offset, int best_answer) const {
  const bool information_gain = best_answer < 0;
  const int first = information_gain ? 0 : best_answer;
  const int last = information_gain ? static_cast<int>(answers_.size()) - 1 : best_answer;
  const auto reference = ws.rewards.col(0).segment(begin, rows).array();
  ws.item_weights.topRows(rows).setZero();
  ws.subset_weights.topRows(rows).setZero();
  for (int a = first; a <= last; ++a) {
    if (information_gain && !(ws.mean_probabilities[a] > 0.0)) continue;
    const Step* step = &steps_[static_cast<size_t>(a) * steps_per_answer_];
    auto weight = ws.answer_probability.head(rows).array();
    weight = ws.exp_rewards.col(step[0].item).segment(offset, rows).array() *
             ws.inverse_sums.col(step[0].subset).segment(offset, rows).array();
    for (int k = 1; k < steps_per_answer_; ++k) {
      weight *= ws.exp_rewards.col(step[k].item).segment(offset, rows).array() *
                ws.inverse_sums.col(step[k].subset).segment(offset, rows).array();
    }
    if (information_gain) {
      auto log_p = ws.answer_log_probability.head(rows).array();
      log_p = ws.rewards.col(step[0].item).segment(begin, rows).array() - reference -
              ws.log_sums.col(step[0].subset).segment(offset, rows).array();
      for (int k = 1; k < steps_per_answer_; ++k) {
        log_p += ws.rewards.col(step[k].item).segment(begin, rows).array() - reference -
                 ws.log_sums.col(step[k].subset).segment(offset, rows).array();
      }
      weight *= log_p - ws.log_mean_probabilities[a];
    }
    for (int k = 0; k < steps_per_answer_; ++k) {
      ws.item_weights.col(step[k].item).head(rows).array() += weight;
      ws.subset_weights.col(step[k].subset).head(rows).array() += weight;
    }
  }
  auto through_subsets = ws.answer_log_probability.head(rows).array();
  for (int i = 0; i < num_columns_; ++i) {
    const std::vector<int>& subsets = subsets_of_item_[i];
    through_subsets = ws.subset_weights.col(subsets[0]).head(rows).array() *
                      ws.inverse_sums.col(subsets[0]).segment(offset, rows).array();
    for (size_t j = 1; j < subsets.size(); ++j) {
      through_subsets += ws.subset_weights.col(subsets[j]).head(rows).array() *
                         ws.inverse_sums.col(subsets[j]).segment(offset, rows).array();
    }
    ws.d_rewards.col(i).head(rows).array() =
        ws.item_weights.col(i).head(rows).array() -
        ws.exp_rewards.col(i).segment(offset, rows).array() * through_subsets;
  }
}

void QueryObjective::GradientChunkExact(ObjectiveWorkspace& ws, Eigen::Index begin,
                                        Eigen::Index rows, int best_answer) const {
  const bool information_gain = best_answer < 0;
  const int first = information_gain ? 0 : best_answer;
  const int last = information_gain ? static_cast<int>(answers_.size()) - 1 : best_answer;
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
    for (int i = 0; i < num_columns_; ++i) {
      double through_subsets = 0.0;
      for (int m : subsets_of_item_[i]) {
        through_subsets +=
            ws.sample_subset_weights[m] * std::exp(ws.rewards(sample, i) - ws.sample_log_sums[m]);
      }
      ws.d_rewards(r, i) = ws.sample_item_weights[i] - through_subsets;
    }
  }
}

void QueryObjective::RewardsChunk(const Eigen::Ref<const Eigen::MatrixXd>& options,
                                  ObjectiveWorkspace& ws, Eigen::Index begin,
                                  Eigen::Index rows) const {
  // By hand rather than one GEMM: the chunk of samples is read once, and stays in L1.
  const Eigen::MatrixXd& samples = *samples_;
  const Eigen::Index dim = samples.cols();
  for (int i = 0; i < num_options_; ++i) {
    auto r = ws.rewards.col(i).segment(begin, rows);
    r = (beta_ * options(i, 0)) * samples.col(0).segment(begin, rows);
    for (Eigen::Index j = 1; j < dim; ++j)
      r += (beta_ * options(i, j)) * samples.col(j).segment(begin, rows);
  }
  if (num_columns_ > num_options_) {
    // The tie pseudo-option: β w·mean(Φ) + log ν = mean of the options' rewards + log ν.
    auto tie = ws.rewards.col(num_options_).segment(begin, rows);
    tie = ws.rewards.col(0).segment(begin, rows);
    for (int i = 1; i < num_options_; ++i) tie += ws.rewards.col(i).segment(begin, rows);
    tie.array() = tie.array() * (1.0 / num_options_) + column_bias_[num_options_];
  }
}

void QueryObjective::AddGradientChunk(ObjectiveWorkspace& ws, Eigen::Index begin,
                                      Eigen::Index rows) const {
  const Eigen::MatrixXd& samples = *samples_;
  for (Eigen::Index j = 0; j < samples.cols(); ++j) {
    const auto w = samples.col(j).segment(begin, rows);
    for (int i = 0; i < num_options_; ++i)
      ws.gradient_sum(i, j) += ws.d_rewards.col(i).head(rows).dot(w);
  }
}

double QueryObjective::EvaluateApproxPair(const Eigen::Ref<const Eigen::MatrixXd>& options,
                                          ObjectiveWorkspace& ws, Eigen::MatrixXd* gradient) const {
  // P(pick 0 | w) = min(1, exp(β(r_0 − r_1))), P(pick 1 | w) = min(1, exp(β(r_1 − r_0))); the
  // flat side (P = 1) has zero derivative. Per chunk: d = r_0 − r_1, P_a = exp(min(0, ±d)).
  const Eigen::MatrixXd& samples = *samples_;
  const Eigen::Index num_samples = samples.rows();
  const Eigen::Index chunk = chunk_rows_;
  const double count = static_cast<double>(num_samples);
  // approx_pair_weak: "about the same" never removes the least volume, since its mean probability
  // ν / (2 cosh(d/2) + ν) <= 1/3 while max(P̄_0, P̄_1) >= 1/2 (one of P_0, P_1 is 1 for every w):
  // its value and gradient are approx_pair's.
  ws.rewards.resize(num_samples, 2);
  ws.exp_rewards.resize(num_samples, 2);
  ws.mean_probabilities.setZero(2);
  for (Eigen::Index begin = 0; begin < num_samples; begin += chunk) {
    const Eigen::Index rows = std::min(chunk, num_samples - begin);
    RewardsChunk(options, ws, begin, rows);
    const auto difference =
        (ws.rewards.col(0).segment(begin, rows) - ws.rewards.col(1).segment(begin, rows)).array();
    auto p0 = ws.exp_rewards.col(0).segment(begin, rows);
    auto p1 = ws.exp_rewards.col(1).segment(begin, rows);
    // Clamped at −700: below it exp is 0 to double precision anyway, and the fast exp needs it.
    p0.array() = difference.min(0.0).max(-700.0);
    p1.array() = (-difference).min(0.0).max(-700.0);
    vector_math::ExpInPlace(p0.data(), rows);
    vector_math::ExpInPlace(p1.data(), rows);
    ws.mean_probabilities[0] += p0.sum();
    ws.mean_probabilities[1] += p1.sum();
  }
  ws.mean_probabilities /= count;
  const int best = ws.mean_probabilities[1] > ws.mean_probabilities[0] ? 1 : 0;
  const double value = 1.0 - ws.mean_probabilities[best];
  if (gradient != nullptr) {
    const int other = 1 - best;
    ws.d_rewards.resize(chunk, 2);
    ws.gradient_sum.setZero(2, samples.cols());
    for (Eigen::Index begin = 0; begin < num_samples; begin += chunk) {
      const Eigen::Index rows = std::min(chunk, num_samples - begin);
      const auto p = ws.exp_rewards.col(best).segment(begin, rows).array();
      // P < 1 exactly where the exponential side is active.
      ws.d_rewards.col(best).head(rows).array() = (p < 1.0).select(p, 0.0);
      ws.d_rewards.col(other).head(rows) = -ws.d_rewards.col(best).head(rows);
      AddGradientChunk(ws, begin, rows);
    }
    *gradient = ws.gradient_sum * (-beta_ / count);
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
  // |β w·Φ_i| <= β max‖w‖ ‖Φ_i‖: refuse what could overflow rather than return NaN.
  if (!(beta_ * max_sample_norm_ * options.rowwise().norm().maxCoeff() < kMaxReward)) {
    throw std::invalid_argument(
        "QueryObjective::Evaluate: options too large (β w·Φ could overflow)");
  }
  const Eigen::Index num_samples = samples.rows();
  if (StrictModel(model_) == AnswerModel::kApproxPair)
    return EvaluateApproxPair(options, ws, gradient);
  ws.rewards.resize(num_samples, num_columns_);

  const Eigen::Index num_answers = static_cast<Eigen::Index>(answers_.size());
  const Eigen::Index num_subsets = static_cast<Eigen::Index>(subsets_.size());
  const Eigen::Index chunk = chunk_rows_;
  const Eigen::Index num_chunks = (num_samples + chunk - 1) / chunk;
  const bool information_gain = kind_ == ObjectiveKind::kInformationGain;
  const bool need_gradient = gradient != nullptr;
  // Keep the per-sample terms from the value pass for the gradient pass when they fit.
  const Eigen::Index per_sample = num_columns_ + (information_gain ? 2 : 1) * num_subsets;
  const bool stored = need_gradient && num_samples * per_sample <= max_stored_doubles_;
  const Eigen::Index buffer_rows = stored ? num_samples : chunk;
  ws.probabilities.resize(chunk, num_answers);
  ws.exp_rewards.resize(buffer_rows, num_columns_);
  ws.inverse_sums.resize(buffer_rows, num_subsets);
  ws.log_sums.resize(information_gain ? buffer_rows : 0, information_gain ? num_subsets : 0);
  ws.item_weights.resize(chunk, num_columns_);
  ws.subset_weights.resize(chunk, num_subsets);
  ws.answer_probability.resize(chunk);
  ws.answer_log_probability.resize(chunk);
  ws.mean_probabilities.setZero(num_answers);
  ws.log_mean_probabilities.setZero(num_answers);
  ws.sample_log_sums.resize(num_subsets);
  ws.sample_item_weights.resize(num_columns_);
  ws.sample_subset_weights.resize(num_subsets);
  ws.chunk_is_fast.resize(static_cast<size_t>(num_chunks));

  double sum_p_log_p = 0.0;
  double* entropy_sum = information_gain ? &sum_p_log_p : nullptr;
  for (Eigen::Index c = 0; c < num_chunks; ++c) {
    const Eigen::Index begin = c * chunk;
    const Eigen::Index rows = std::min(chunk, num_samples - begin);
    const Eigen::Index offset = stored ? begin : 0;
    RewardsChunk(options, ws, begin, rows);
    const bool fast = ChunkIsSafe(ws, begin, rows);
    ws.chunk_is_fast[c] = fast ? 1 : 0;
    if (fast) {
      PrepareChunk(ws, begin, rows, offset, information_gain);
      AccumulateChunk(ws, begin, rows, offset, entropy_sum);
    } else {
      AccumulateChunkExact(ws, begin, rows, entropy_sum);
    }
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

  if (need_gradient) {
    ws.d_rewards.resize(chunk, num_columns_);
    ws.gradient_sum.setZero(num_options_, samples.cols());
    for (Eigen::Index c = 0; c < num_chunks; ++c) {
      const Eigen::Index begin = c * chunk;
      const Eigen::Index rows = std::min(chunk, num_samples - begin);
      const Eigen::Index offset = stored ? begin : 0;
      if (ws.chunk_is_fast[c]) {
        if (!stored) PrepareChunk(ws, begin, rows, offset, information_gain);
        GradientChunk(ws, begin, rows, offset, best);
      } else {
        GradientChunkExact(ws, begin, rows, best);
      }
      if (num_columns_ > num_options_) {
        // The tie's reward is the mean of the options': each option gets 1/n of its derivative.
        const auto tie = ws.d_rewards.col(num_options_).head(rows);
        for (int i = 0; i < num_options_; ++i)
          ws.d_rewards.col(i).head(rows) += tie * (1.0 / num_options_);
      }
      AddGradientChunk(ws, begin, rows);
    }
    *gradient = ws.gradient_sum * ((information_gain ? beta_ : -beta_) / count);
  }
  return value;
}

}  // namespace dempref
