#include "learning/simulated_human.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

namespace dempref {
namespace {

Eigen::VectorXd Rewards(const Eigen::VectorXd& w_true,
                        const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model,
                        const char* who) {
  if (options.cols() != w_true.size()) {
    throw std::invalid_argument(std::string(who) + "::Respond: options have " +
                                std::to_string(options.cols()) + " features, w_true has " +
                                std::to_string(w_true.size()));
  }
  ValidateNumOptions(model, static_cast<int>(options.rows()), std::string(who) + "::Respond");
  if (!options.allFinite()) {
    throw std::invalid_argument(std::string(who) + "::Respond: options hold a non-finite value");
  }
  return options * w_true;
}

void CheckWeight(const Eigen::VectorXd& w_true, const char* who) {
  if (w_true.size() == 0 || !w_true.allFinite()) {
    throw std::invalid_argument(std::string(who) + ": w_true must be non-empty and finite");
  }
}

// Our own uniform in [0, 1) from the raw engine bits, so draws do not depend on the standard
// library.
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace

OptimalHuman::OptimalHuman(Eigen::VectorXd w_true) : w_true_(std::move(w_true)) {
  CheckWeight(w_true_, "OptimalHuman");
}

Answer OptimalHuman::Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) {
  const Eigen::VectorXd rewards = Rewards(w_true_, options, model, "OptimalHuman");
  Answer order(rewards.size());
  std::iota(order.begin(), order.end(), 0);
  // Stable: equal rewards keep the lower index first.
  std::stable_sort(order.begin(), order.end(),
                   [&rewards](int a, int b) { return rewards[a] > rewards[b]; });
  if (model != AnswerModel::kRanking) order.resize(1);
  return order;
}

NoisyHuman::NoisyHuman(Eigen::VectorXd w_true, double beta, std::uint64_t seed)
    : w_true_(std::move(w_true)), beta_(beta), rng_(seed) {
  CheckWeight(w_true_, "NoisyHuman");
  if (!std::isfinite(beta_) || beta_ < 0.0) {
    throw std::invalid_argument("NoisyHuman: beta must be finite and >= 0, got " +
                                std::to_string(beta_));
  }
}

Answer NoisyHuman::Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) {
  const Eigen::VectorXd rewards = Rewards(w_true_, options, model, "NoisyHuman");
  if (AllowsAboutTheSame(model)) {
    const std::vector<Answer> answers =
        AllAnswers(AnswerModel::kPickBestWeak, static_cast<int>(rewards.size()));
    const Eigen::VectorXd p = AnswerProbabilities(AnswerModel::kPickBestWeak, beta_, rewards);
    const double u = Uniform(rng_) * p.sum();
    double total = 0.0;
    for (size_t a = 0; a + 1 < answers.size(); ++a) {
      total += p[static_cast<Eigen::Index>(a)];
      if (u < total) return answers[a];
    }
    return answers.back();
  }
  // Plackett–Luce as repeated softmax picks from the options left; a pick (also for approx pairs,
  // whose min(1, ·) is not a distribution) is the first of them.
  std::vector<int> left(rewards.size());
  std::iota(left.begin(), left.end(), 0);
  const size_t picks = model == AnswerModel::kRanking ? left.size() : 1;
  Answer answer;
  std::vector<double> weights;
  while (answer.size() < picks) {
    double top = -std::numeric_limits<double>::infinity();
    for (int i : left) top = std::max(top, beta_ * rewards[i]);
    weights.clear();
    double total = 0.0;
    for (int i : left) {
      total += std::exp(beta_ * rewards[i] - top);
      weights.push_back(total);
    }
    const double u = Uniform(rng_) * total;
    size_t chosen = 0;
    while (chosen + 1 < left.size() && !(u < weights[chosen])) ++chosen;
    answer.push_back(left[chosen]);
    left.erase(left.begin() + static_cast<long>(chosen));
  }
  return answer;
}

UnsureHuman::UnsureHuman(std::unique_ptr<SimulatedHuman> clear, Eigen::VectorXd w_true,
                         double threshold, std::uint64_t seed)
    : clear_(std::move(clear)), w_true_(std::move(w_true)), threshold_(threshold), rng_(seed) {
  if (!clear_) throw std::invalid_argument("UnsureHuman: needs a person for clear queries");
  CheckWeight(w_true_, "UnsureHuman");
  if (!std::isfinite(threshold_) || threshold_ < 0.0) {
    throw std::invalid_argument("UnsureHuman: threshold must be finite and >= 0, got " +
                                std::to_string(threshold_));
  }
}

Answer UnsureHuman::Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) {
  const Eigen::VectorXd rewards = Rewards(w_true_, options, model, "UnsureHuman");
  if (!(rewards.maxCoeff() - rewards.minCoeff() < threshold_)) {
    return clear_->Respond(options, model);
  }
  if (AllowsAboutTheSame(model)) return {kAboutTheSame};
  // Forced to choose between options they cannot tell apart: a uniformly random order (its first
  // entry for a pick), by Fisher–Yates on our own uniform.
  Answer order(rewards.size());
  std::iota(order.begin(), order.end(), 0);
  for (std::size_t i = order.size() - 1; i > 0; --i) {
    const auto j = static_cast<std::size_t>(Uniform(rng_) * static_cast<double>(i + 1));
    std::swap(order[i], order[std::min(j, i)]);
  }
  if (model != AnswerModel::kRanking) order.resize(1);
  return order;
}

}  // namespace dempref
