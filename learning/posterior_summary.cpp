#include "learning/posterior_summary.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dempref {

PosteriorSummary SummarizeSamples(const Eigen::Ref<const Eigen::MatrixXd>& samples) {
  if (samples.rows() == 0 || samples.cols() == 0) {
    throw std::invalid_argument("SummarizeSamples: no samples (" + std::to_string(samples.rows()) +
                                " x " + std::to_string(samples.cols()) + ")");
  }
  PosteriorSummary summary;
  const Eigen::RowVectorXd mean = samples.colwise().mean();
  const double norm = mean.norm();
  // A zero mean (e.g. perfectly symmetric samples) has no direction; report it as is.
  summary.mean =
      norm > 0.0 ? Eigen::VectorXd(mean.transpose() / norm) : Eigen::VectorXd(mean.transpose());
  // Population variance (divide by S), as numpy's var in the reference's records.
  summary.variance = (samples.rowwise() - mean).array().square().colwise().mean().transpose();
  return summary;
}

double ExpectedCosine(const Eigen::Ref<const Eigen::MatrixXd>& samples,
                      const Eigen::Ref<const Eigen::VectorXd>& w_true) {
  if (samples.cols() != w_true.size()) {
    throw std::invalid_argument("ExpectedCosine: samples have " + std::to_string(samples.cols()) +
                                " columns but w_true has size " + std::to_string(w_true.size()));
  }
  if (samples.rows() == 0) throw std::invalid_argument("ExpectedCosine: no samples");
  const double true_norm = w_true.norm();
  if (!(true_norm > 0.0) || !std::isfinite(true_norm)) {
    throw std::invalid_argument("ExpectedCosine: w_true must be non-zero and finite");
  }
  const Eigen::VectorXd dots = samples * (w_true / true_norm);
  const Eigen::VectorXd norms = samples.rowwise().norm();
  double sum = 0.0;
  for (Eigen::Index s = 0; s < samples.rows(); ++s) {
    if (!(norms[s] > 0.0)) {
      throw std::invalid_argument("ExpectedCosine: sample row " + std::to_string(s) +
                                  " is zero (no direction)");
    }
    sum += dots[s] / norms[s];
  }
  return sum / static_cast<double>(samples.rows());
}

}  // namespace dempref
