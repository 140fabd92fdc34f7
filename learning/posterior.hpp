#pragma once
// The unnormalised posterior over reward weights (paper §III–IV): uniform on the unit ball, times
// the demonstrations' Bayesian-IRL term exp(β_D Σ_i w·Φ(ξ_i^D)), times the likelihood of every
// answer.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "learning/answer_model.hpp"

namespace dempref {

// One query the person answered: the options shown (one row per option, n x F) and their answer.
struct AnsweredQuery {
  Eigen::MatrixXd options;
  Answer answer;
  AnswerModel model = AnswerModel::kRanking;
};

struct PosteriorModel {
  int dim = 0;                       // feature dimension F
  double beta_demo = 0.1;            // β_D, the demonstrations' rationality
  double beta_pref = 5.0;            // β_R, the answers' rationality
  Eigen::VectorXd demo_feature_sum;  // Σ_i Φ(ξ_i^D) (size dim; zero without demonstrations)
  std::vector<AnsweredQuery> queries;

  explicit PosteriorModel(int feature_dim = 0);
  void AddDemonstration(const Eigen::Ref<const Eigen::VectorXd>& features);
  void AddAnswer(
      AnsweredQuery query);  // validates sizes and the answer; throws std::invalid_argument

  // log density up to a constant; -infinity outside the open unit ball.
  double LogDensity(const Eigen::Ref<const Eigen::VectorXd>& w) const;
  bool IsValid(std::string* why) const;
};

// The same log density, laid out for the sampler's inner loop: every option row pre-scaled by β_R
// and stacked in answer order (ranking order, the pick first, or Φ_best − Φ_other for approx
// pairs; a weak pick-best query adds the tie's row β mean(Φ)), so one evaluation is one
// matrix-vector product plus a few exp/log per query. Immutable after construction; one scratch
// vector per thread.
class CompiledPosterior {
 public:
  // Throws std::invalid_argument if the model is not valid.
  explicit CompiledPosterior(const PosteriorModel& model);

  int dim() const { return dim_; }
  // Equals PosteriorModel::LogDensity(w) (to rounding); `scratch` is resized once and then reused.
  double LogDensity(const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::VectorXd* scratch) const;

 private:
  struct Term {
    AnswerModel model;
    int first_row;
    int num_rows;
  };
  int dim_ = 0;
  Eigen::VectorXd demo_weight_;  // β_D Σ_i Φ(ξ_i^D)
  Eigen::MatrixXd rows_;         // β_R-scaled option rows, one block per answered query
  Eigen::VectorXd row_bias_;     // added to rows_ w: log ν on the tie rows of pick_best_weak terms
  bool has_bias_ = false;        // some bias is non-zero (ν != 1)
  std::vector<Term> terms_;
};

}  // namespace dempref
