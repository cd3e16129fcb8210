#pragma once
// One state's comparison of the generated model against KDL and against itself. Shared by
// the gtest suite (asserts each error) and lwrctl_model_report (prints the maxima).
//
// Error measure (all entries): e(A, B) = max_ij |A_ij - B_ij| / max(1, ||B||_F), i.e. the
// absolute entry error scaled by the reference's Frobenius norm when that exceeds 1 (SI
// units: N m, kg m^2, m, m/s^2).
#include <memory>
#include <string>

#include "kdl_reference.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::test {

template <typename A, typename B>
double scaled_error(const A& actual, const B& reference) {
  const double scale = std::max(1.0, reference.norm());
  return (actual - reference).cwiseAbs().maxCoeff() / scale;
}

struct KdlErrors {
  double mass = 0;          // M
  double coriolis = 0;      // C(q, qd) qd vs ChainDynParam::JntToCoriolis
  double coriolis_matrix = 0;  // C vs KDL columns (c(qd + e_j) - c(qd - e_j)) / 4
  double gravity = 0;       // g
  double jac_tool = 0;      // J of the tool tip
  double jac_wrist = 0;     // J of the origin of DH frame 5
  double jdot_qd_tool = 0;  // Jdot qd (ChainJntToJacDotSolver, hybrid)
  double jdot_qd_wrist = 0;
  double jdot_tool = 0;     // full Jdot matrix of the tool tip
  double fk = 0;            // max over link frames 1..7 and the tool frame (R and p)
};

struct SelfErrors {
  double rnea = 0;          // RNEA(q, qd, qdd) vs M qdd + C qd + g
  double skew = 0;          // dM/dt (central difference along qd) vs C + C^T
  double skew_exact = 0;    // dM/dt (dual numbers through the generated template) vs C + C^T
  double jdot_exact = 0;    // dJ/dt (dual numbers) vs point_jacobian_dot, tool tip and wrist
  double jdot_fd_tool = 0;  // Jdot vs central difference of J along qd, tool tip
  double jdot_fd_wrist = 0;
  double jdot_qd_consistency = 0;  // point_jacobian_dot_qd vs point_jacobian_dot * qd
};

class ModelChecker {
 public:
  explicit ModelChecker(const KdlModel& kdl);  // the generated code with nominal_params()
  ModelChecker(const KdlModel& kdl, const model::Params& params);
  ~ModelChecker();
  KdlErrors against_kdl(const State& s);
  SelfErrors against_itself(const State& s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lwrctl::test
