#include "domains/domain.hpp"

#include <stdexcept>
#include <string>

namespace dempref {
namespace {

// "rows x cols" of a matrix argument, for messages.
std::string Shape(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

}  // namespace

void Domain::FeaturesAndJacobians(DomainWorkspace& workspace, const ConstVecRef& scenario,
                                  const ConstVecRef& controls, VecRef features, MatRef d_scenario,
                                  MatRef d_controls) const {
  const int f = FeatureDim(), s = ScenarioDim(), c = ControlDim();
  const auto fail = [&](const std::string& what) {
    throw std::invalid_argument(Name() + " FeaturesAndJacobians: " + what);
  };
  if (scenario.size() != s) {
    fail("scenario has size " + std::to_string(scenario.size()) + ", expected " +
         std::to_string(s) + " (ScenarioDim)");
  }
  if (controls.size() != c) {
    fail("controls has size " + std::to_string(controls.size()) + ", expected " +
         std::to_string(c) + " (ControlDim)");
  }
  if (features.size() != f) {
    fail("features has size " + std::to_string(features.size()) + ", expected " +
         std::to_string(f) + " (FeatureDim)");
  }
  if (d_scenario.rows() != f || d_scenario.cols() != s) {
    fail("d_scenario is " + Shape(d_scenario.rows(), d_scenario.cols()) + ", expected " +
         Shape(f, s) + " (FeatureDim x ScenarioDim)");
  }
  if (d_controls.rows() != f || d_controls.cols() != c) {
    fail("d_controls is " + Shape(d_controls.rows(), d_controls.cols()) + ", expected " +
         Shape(f, c) + " (FeatureDim x ControlDim)");
  }
  DoFeaturesAndJacobians(workspace, scenario, controls, features, d_scenario, d_controls);
}

}  // namespace dempref
