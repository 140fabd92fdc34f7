#pragma once
// The paper's low/high-quality demonstration experiment: score each demonstration by the m that its
// posterior alone reaches (β_D term only), and pick the worst, the median and the best.

#include <Eigen/Core>
#include <vector>

#include "domains/domain.hpp"
#include "learning/sampler.hpp"

namespace dempref {

struct DemonstrationScore {
  int index = 0;   // position in the input list
  double m = 0.0;  // E[cos(w, w_true)] of the demonstration-only posterior
};

struct DemonstrationSelection {
  std::vector<DemonstrationScore> scores;  // sorted by m, lowest first
  int worst = 0, median = 0, best = 0;     // indices into the input list
};

// Throws std::invalid_argument when the list is empty or sizes disagree with w_true.
DemonstrationSelection SelectDemonstrations(const std::vector<Trajectory>& demonstrations,
                                            const Eigen::VectorXd& w_true, double beta_demo,
                                            const SamplerOptions& sampler);

}  // namespace dempref
