#pragma once
// Simulated people for experiments and tests: they answer queries from their own true weight.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <random>

#include "learning/answer_model.hpp"

namespace dempref {

class SimulatedHuman {
 public:
  virtual ~SimulatedHuman() = default;
  // Answer for the options (n x F rows) under the model (a ranking, or one pick).
  virtual Answer Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) = 0;
};

// Sorts the options by w_true·Φ, best first (ties keep the lower index first).
class OptimalHuman : public SimulatedHuman {
 public:
  explicit OptimalHuman(Eigen::VectorXd w_true);
  Answer Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) override;

 private:
  Eigen::VectorXd w_true_;
};

// Answers by sampling the Plackett–Luce (ranking) or softmax (pick) model with its own β. Approx
// pairs are answered by the exact softmax, since min(1, exp(·)) is not a distribution.
// Deterministic per seed (our own uniform from the raw engine bits).
class NoisyHuman : public SimulatedHuman {
 public:
  NoisyHuman(Eigen::VectorXd w_true, double beta, std::uint64_t seed);
  Answer Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) override;

 private:
  Eigen::VectorXd w_true_;
  double beta_;
  std::mt19937_64 rng_;
};

}  // namespace dempref
