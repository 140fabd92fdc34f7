#pragma once
// Simulated demonstrations for a true weight: receding-horizon MPC on Driver, and multi-start
// maximisation of w·Φ (like the reference's 100 restarts) on any domain.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "domains/domain.hpp"
#include "domains/driver/driver_domain.hpp"

namespace dempref {

struct MpcOptions {
  int horizon = 5;             // planned steps (the reference's 5)
  double control_cost = 0.01;  // weight of ‖u‖² per planned step
  int max_evaluations = 200;   // per MPC step
  bool IsValid(std::string* why) const;
};

// A Driver demonstration: at each step plan `horizon` controls maximising Σ w·φ − c‖u‖² against
// the other car's real predicted motion, execute the first, warm-start the next plan from the rest.
// `demo_domain` sets the length (50 steps, x1..x50 for the reference's demonstrations).
Trajectory DriverMpcDemonstration(const DriverDomain& demo_domain, const Eigen::VectorXd& w_true,
                                  const MpcOptions& options = {});

struct DemonstrationOptions {
  int num_starts = 20;        // random restarts (the reference used 100; costly on physics domains)
  int max_evaluations = 200;  // per start (the reference allowed 1000)
  int threads = 1;
  std::uint64_t seed = 0;
  bool IsValid(std::string* why) const;
};

// The best of num_starts local maximisations of w·Φ over the controls, in the domain's default
// scenario.
Trajectory OptimizedDemonstration(const Domain& domain, const Eigen::VectorXd& w_true,
                                  const DemonstrationOptions& options = {});

// MPC for Driver, multi-start for the others. `domain` is the demonstration-horizon domain.
Trajectory SimulateDemonstration(const Domain& domain, const Eigen::VectorXd& w_true,
                                 const DemonstrationOptions& options = {});

}  // namespace dempref
