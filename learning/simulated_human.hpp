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
// pairs are answered by the exact softmax, since min(1, exp(·)) is not a distribution; both weak
// models by pick_best_weak's (Davidson–Luce) distribution, "about the same" included.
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

// A person who cannot tell options apart when their rewards w_true·Φ all lie within `threshold`
// (max − min < threshold): where the model allows it they answer "about the same", else they must
// choose and choose uniformly at random (a random ranking, or a random pick). Queries they can
// tell apart go to `clear` (an optimal or noisy person). threshold 0 never hesitates.
// Deterministic per seed.
class UnsureHuman : public SimulatedHuman {
 public:
  // Throws std::invalid_argument for a null `clear`, a bad w_true or a threshold not finite >= 0.
  UnsureHuman(std::unique_ptr<SimulatedHuman> clear, Eigen::VectorXd w_true, double threshold,
              std::uint64_t seed);
  Answer Respond(const Eigen::Ref<const Eigen::MatrixXd>& options, AnswerModel model) override;

 private:
  std::unique_ptr<SimulatedHuman> clear_;
  Eigen::VectorXd w_true_;
  double threshold_;
  std::mt19937_64 rng_;
};

}  // namespace dempref
