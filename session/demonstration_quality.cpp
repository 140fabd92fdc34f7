#include "session/demonstration_quality.hpp"

#include <algorithm>
#include <stdexcept>

#include "learning/posterior.hpp"
#include "learning/posterior_summary.hpp"

namespace dempref {

DemonstrationSelection SelectDemonstrations(const std::vector<Trajectory>& demonstrations,
                                            const Eigen::VectorXd& w_true, double beta_demo,
                                            const SamplerOptions& sampler) {
  if (demonstrations.empty())
    throw std::invalid_argument("select demonstrations: the list is empty");
  DemonstrationSelection selection;
  for (size_t i = 0; i < demonstrations.size(); ++i) {
    const Eigen::VectorXd& phi = demonstrations[i].features;
    if (phi.size() != w_true.size()) {
      throw std::invalid_argument("select demonstrations: demonstration " + std::to_string(i) +
                                  " has " + std::to_string(phi.size()) + " features, w_true has " +
                                  std::to_string(w_true.size()));
    }
    PosteriorModel model(static_cast<int>(phi.size()));
    model.beta_demo = beta_demo;
    model.AddDemonstration(phi);
    const Eigen::MatrixXd samples = SamplePosterior(model, sampler);
    selection.scores.push_back({static_cast<int>(i), ExpectedCosine(samples, w_true)});
  }
  std::stable_sort(
      selection.scores.begin(), selection.scores.end(),
      [](const DemonstrationScore& a, const DemonstrationScore& b) { return a.m < b.m; });
  selection.worst = selection.scores.front().index;
  selection.median = selection.scores[selection.scores.size() / 2].index;
  selection.best = selection.scores.back().index;
  return selection;
}

}  // namespace dempref
