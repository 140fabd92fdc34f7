#pragma once
// What a session reports about a sample set: the normalised mean, per-dimension variance and the
// paper's metric m = E_w[cos(w, w_true)].

#include <Eigen/Core>

namespace dempref {

struct PosteriorSummary {
  Eigen::VectorXd mean;      // mean of the samples, normalised to unit length
  Eigen::VectorXd variance;  // per-dimension variance of the samples
};

PosteriorSummary SummarizeSamples(const Eigen::Ref<const Eigen::MatrixXd>& samples);

// m = mean over samples of cos(w_s, w_true). Throws std::invalid_argument if w_true is zero or
// sizes differ.
double ExpectedCosine(const Eigen::Ref<const Eigen::MatrixXd>& samples,
                      const Eigen::Ref<const Eigen::VectorXd>& w_true);

}  // namespace dempref
