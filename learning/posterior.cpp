#include "learning/posterior.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

namespace dempref {
namespace {

constexpr double kMinusInfinity = -std::numeric_limits<double>::infinity();

// Empty string when the query fits a model of `dim` features, else what is wrong with it.
std::string QueryProblem(const AnsweredQuery& query, int dim) {
  if (query.options.cols() != dim) {
    return "options have " + std::to_string(query.options.cols()) + " features, the model has " +
           std::to_string(dim);
  }
  if (!query.options.allFinite()) return "options hold a non-finite feature value";
  try {
    ValidateAnswer(query.model, static_cast<int>(query.options.rows()), query.answer);
  } catch (const std::invalid_argument& error) {
    return error.what();
  }
  return "";
}

}  // namespace

PosteriorModel::PosteriorModel(int feature_dim) : dim(feature_dim) {
  if (feature_dim < 0) {
    throw std::invalid_argument("PosteriorModel: feature_dim must be >= 0, got " +
                                std::to_string(feature_dim));
  }
  demo_feature_sum = Eigen::VectorXd::Zero(feature_dim);
}

void PosteriorModel::AddDemonstration(const Eigen::Ref<const Eigen::VectorXd>& features) {
  if (features.size() != dim) {
    throw std::invalid_argument("PosteriorModel::AddDemonstration: demonstration has " +
                                std::to_string(features.size()) + " features, the model has " +
                                std::to_string(dim));
  }
  if (!features.allFinite()) {
    throw std::invalid_argument("PosteriorModel::AddDemonstration: non-finite feature value");
  }
  if (demo_feature_sum.size() != dim) demo_feature_sum = Eigen::VectorXd::Zero(dim);
  demo_feature_sum += features;
}

void PosteriorModel::AddAnswer(AnsweredQuery query) {
  const std::string problem = QueryProblem(query, dim);
  if (!problem.empty()) {
    throw std::invalid_argument("PosteriorModel::AddAnswer (query " +
                                std::to_string(queries.size()) + "): " + problem);
  }
  queries.push_back(std::move(query));
}

double PosteriorModel::LogDensity(const Eigen::Ref<const Eigen::VectorXd>& w) const {
  if (w.size() != dim) {
    throw std::invalid_argument("PosteriorModel::LogDensity: w has size " +
                                std::to_string(w.size()) + ", the model has " +
                                std::to_string(dim) + " features");
  }
  if (!(w.squaredNorm() < 1.0)) return kMinusInfinity;
  double log_density = 0.0;
  if (demo_feature_sum.size() == dim) log_density += beta_demo * w.dot(demo_feature_sum);
  for (const AnsweredQuery& query : queries) {
    log_density += AnswerLogLikelihood(query.model, beta_pref, w, query.options, query.answer);
  }
  return log_density;
}

bool PosteriorModel::IsValid(std::string* why) const {
  auto fail = [why](const std::string& text) {
    if (why != nullptr) *why = text;
    return false;
  };
  if (dim < 1) return fail("posterior: dim must be >= 1, got " + std::to_string(dim));
  if (demo_feature_sum.size() != dim) {
    return fail("posterior: demo_feature_sum has size " + std::to_string(demo_feature_sum.size()) +
                ", expected " + std::to_string(dim));
  }
  if (!demo_feature_sum.allFinite()) return fail("posterior: demo_feature_sum is not finite");
  if (!std::isfinite(beta_demo) || beta_demo < 0.0) {
    return fail("posterior: beta_demo must be finite and >= 0, got " + std::to_string(beta_demo));
  }
  if (!std::isfinite(beta_pref) || beta_pref < 0.0) {
    return fail("posterior: beta_pref must be finite and >= 0, got " + std::to_string(beta_pref));
  }
  for (size_t q = 0; q < queries.size(); ++q) {
    const std::string problem = QueryProblem(queries[q], dim);
    if (!problem.empty()) return fail("posterior: query " + std::to_string(q) + ": " + problem);
  }
  return true;
}

CompiledPosterior::CompiledPosterior(const PosteriorModel& model) {
  std::string why;
  if (!model.IsValid(&why)) throw std::invalid_argument("CompiledPosterior: " + why);
  dim_ = model.dim;
  demo_weight_ = model.beta_demo * model.demo_feature_sum;
  int total_rows = 0;
  for (const AnsweredQuery& query : model.queries) {
    const int n = static_cast<int>(query.options.rows());
    switch (query.model) {
      case AnswerModel::kApproxPair:
      case AnswerModel::kApproxPairWeak:
        total_rows += 1;
        break;
      case AnswerModel::kPickBestWeak:
        total_rows += n + 1;  // the tie is one more row
        break;
      default:
        total_rows += n;
    }
  }
  rows_.resize(total_rows, dim_);
  row_bias_ = Eigen::VectorXd::Zero(total_rows);
  int row = 0;
  for (const AnsweredQuery& query : model.queries) {
    const int n = static_cast<int>(query.options.rows());
    const double beta = model.beta_pref;
    switch (query.model) {
      case AnswerModel::kRanking:
        for (int k = 0; k < n; ++k) rows_.row(row + k) = beta * query.options.row(query.answer[k]);
        terms_.push_back({query.model, row, n});
        row += n;
        break;
      case AnswerModel::kPickBest: {
        // The pick first, then the others in their order.
        rows_.row(row) = beta * query.options.row(query.answer[0]);
        int next = row + 1;
        for (int i = 0; i < n; ++i) {
          if (i != query.answer[0]) rows_.row(next++) = beta * query.options.row(i);
        }
        terms_.push_back({query.model, row, n});
        row += n;
        break;
      }
      case AnswerModel::kPickBestWeak: {
        // A pick-best term over n + 1 choices: the tie's row is β mean(Φ) with bias log ν.
        const Eigen::RowVectorXd tie = beta * query.options.colwise().mean();
        const double tie_bias = std::log(kAboutTheSameWeight);
        const int pick = query.answer[0];
        int next = row + 1;
        if (pick == kAboutTheSame) {
          rows_.row(row) = tie;
          row_bias_[row] = tie_bias;
          for (int i = 0; i < n; ++i) rows_.row(next++) = beta * query.options.row(i);
        } else {
          rows_.row(row) = beta * query.options.row(pick);
          for (int i = 0; i < n; ++i) {
            if (i != pick) rows_.row(next++) = beta * query.options.row(i);
          }
          rows_.row(next) = tie;
          row_bias_[next] = tie_bias;
        }
        has_bias_ = has_bias_ || tie_bias != 0.0;
        terms_.push_back({AnswerModel::kPickBest, row, n + 1});
        row += n + 1;
        break;
      }
      case AnswerModel::kApproxPair:
      case AnswerModel::kApproxPairWeak: {
        const int best = query.answer[0];
        if (best == kAboutTheSame) {
          rows_.row(row) = beta * (query.options.row(0) - query.options.row(1));
          terms_.push_back({AnswerModel::kApproxPairWeak, row, 1});
        } else {
          rows_.row(row) = beta * (query.options.row(best) - query.options.row(1 - best));
          terms_.push_back({AnswerModel::kApproxPair, row, 1});
        }
        row += 1;
        break;
      }
    }
  }
}

double CompiledPosterior::LogDensity(const Eigen::Ref<const Eigen::VectorXd>& w,
                                     Eigen::VectorXd* scratch) const {
  if (w.size() != dim_) {
    throw std::invalid_argument("CompiledPosterior::LogDensity: w has size " +
                                std::to_string(w.size()) + ", expected " + std::to_string(dim_));
  }
  if (!(w.squaredNorm() < 1.0)) return kMinusInfinity;
  Eigen::VectorXd& rewards = *scratch;
  rewards.resize(rows_.rows());
  rewards.noalias() = rows_ * w;
  if (has_bias_) rewards += row_bias_;
  double log_density = demo_weight_.dot(w);
  const double* r = rewards.data();
  for (const Term& term : terms_) {
    const double* t = r + term.first_row;
    const int n = term.num_rows;
    switch (term.model) {
      case AnswerModel::kApproxPair:
        log_density += std::min(0.0, t[0]);
        break;
      case AnswerModel::kApproxPairWeak:  // only "about the same" terms (picks are kApproxPair)
        log_density += ApproxPairTieLogProbability(t[0]);
        break;
      case AnswerModel::kPickBestWeak:  // compiled as kPickBest terms
        break;
      case AnswerModel::kPickBest: {
        double top = t[0];
        for (int i = 1; i < n; ++i) top = std::max(top, t[i]);
        double sum = 0.0;
        for (int i = 0; i < n; ++i) sum += std::exp(t[i] - top);
        log_density += t[0] - top - std::log(sum);
        break;
      }
      case AnswerModel::kRanking: {
        // Fast path: one exp per option and one log of the product of the tail sums. The product
        // stays far from underflow unless some tail is astronomically unlikely; then go stepwise.
        double top = t[0];
        for (int i = 1; i < n; ++i) top = std::max(top, t[i]);
        double tail = std::exp(t[n - 1] - top);
        double product = 1.0;
        double shifted_sum = 0.0;
        for (int k = n - 2; k >= 0; --k) {
          tail += std::exp(t[k] - top);
          product *= tail;
          shifted_sum += t[k] - top;
        }
        if (n <= kMaxRankingOptions && product > 1e-290) {
          log_density += shifted_sum - std::log(product);
        } else {
          double tail_lse = t[n - 1];
          for (int k = n - 2; k >= 0; --k) {
            const double hi = std::max(t[k], tail_lse);
            tail_lse = hi + std::log1p(std::exp(std::min(t[k], tail_lse) - hi));
            log_density += t[k] - tail_lse;
          }
        }
        break;
      }
    }
  }
  return log_density;
}

}  // namespace dempref
