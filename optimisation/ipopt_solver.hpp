#pragma once
// Box-bounded maximisation with Ipopt (limited-memory Hessian), behind plain callbacks so the query
// optimiser does not see Ipopt's types.

#include <Eigen/Core>
#include <functional>
#include <string>

namespace dempref {

struct IpoptCallbacks {
  // Objective at x; fills grad (size of x) when not null.
  std::function<double(const Eigen::Ref<const Eigen::VectorXd>&, double*)> value_and_gradient;
  // Checked every iteration; true ends the solve.
  std::function<bool()> should_stop;
};

// Returns false when Ipopt failed outright (the message says why); stopping early is not a failure.
bool MaximizeWithIpopt(const IpoptCallbacks& callbacks, const Eigen::VectorXd& lower,
                       const Eigen::VectorXd& upper, const Eigen::VectorXd& x0, int max_iterations,
                       double tolerance, std::string* message);

}  // namespace dempref
