// lwrctl_model_report: the model checks against Orocos KDL (and against itself) as a short
// table of maximum errors over N seeded random states within the joint limits.
//   lwrctl_model_report [--states N] [--seed S] [--params FILE]
// --params builds the KDL reference from another parameter file (the generated code keeps the
// baked-in model/lwr4.json), e.g. to see that the checks catch a parameter mismatch.
// Exit status 0 when every maximum is within its bound (the bounds of tests/model).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "kdl_reference.hpp"
#include "model_checks.hpp"

namespace {

struct Row {
  const char* quantity;
  const char* reference;
  double worst;
  double bound;
};

}  // namespace

int main(int argc, char** argv) {
  int states = 1000;
  unsigned long long seed = 20190085ULL;
  std::string params = lwrctl::test::model_params_path();
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--states") == 0) {
      states = std::max(1, std::atoi(argv[i + 1]));
    } else if (std::strcmp(argv[i], "--seed") == 0) {
      seed = std::strtoull(argv[i + 1], nullptr, 10);
    } else if (std::strcmp(argv[i], "--params") == 0) {
      params = argv[i + 1];
    } else {
      std::fprintf(stderr, "usage: %s [--states N] [--seed S] [--params FILE]\n", argv[0]);
      return 2;
    }
  }
  using namespace lwrctl::test;
  const KdlModel kdl = load_kdl_model(params);
  ModelChecker checker(kdl);
  StateSampler sampler(kdl, seed);
  KdlErrors k;
  SelfErrors s;
  for (int n = 0; n < states; ++n) {
    const State st = sampler.next();
    const KdlErrors e = checker.against_kdl(st);
    const SelfErrors f = checker.against_itself(st);
    k.mass = std::max(k.mass, e.mass);
    k.coriolis = std::max(k.coriolis, e.coriolis);
    k.coriolis_matrix = std::max(k.coriolis_matrix, e.coriolis_matrix);
    k.gravity = std::max(k.gravity, e.gravity);
    k.jac_tool = std::max(k.jac_tool, e.jac_tool);
    k.jac_wrist = std::max(k.jac_wrist, e.jac_wrist);
    k.jdot_qd_tool = std::max(k.jdot_qd_tool, e.jdot_qd_tool);
    k.jdot_qd_wrist = std::max(k.jdot_qd_wrist, e.jdot_qd_wrist);
    k.jdot_tool = std::max(k.jdot_tool, e.jdot_tool);
    k.fk = std::max(k.fk, e.fk);
    s.rnea = std::max(s.rnea, f.rnea);
    s.skew = std::max(s.skew, f.skew);
    s.skew_exact = std::max(s.skew_exact, f.skew_exact);
    s.jdot_exact = std::max(s.jdot_exact, f.jdot_exact);
    s.jdot_fd_tool = std::max(s.jdot_fd_tool, f.jdot_fd_tool);
    s.jdot_fd_wrist = std::max(s.jdot_fd_wrist, f.jdot_fd_wrist);
    s.jdot_qd_consistency = std::max(s.jdot_qd_consistency, f.jdot_qd_consistency);
  }
  const Row rows[] = {
      {"M(q)", "KDL ChainDynParam::JntToMass", k.mass, 1e-9},
      {"C(q,qd) qd", "KDL ChainDynParam::JntToCoriolis", k.coriolis, 1e-9},
      {"C(q,qd) matrix", "KDL Coriolis, 14-call polarisation", k.coriolis_matrix, 1e-9},
      {"g(q)", "KDL ChainDynParam::JntToGravity", k.gravity, 1e-9},
      {"J tool tip", "KDL ChainJntToJacSolver", k.jac_tool, 1e-9},
      {"J wrist (frame 5)", "KDL ChainJntToJacSolver", k.jac_wrist, 1e-9},
      {"Jdot qd tool tip", "KDL ChainJntToJacDotSolver", k.jdot_qd_tool, 1e-9},
      {"Jdot qd wrist", "KDL ChainJntToJacDotSolver", k.jdot_qd_wrist, 1e-9},
      {"Jdot tool tip", "KDL ChainJntToJacDotSolver", k.jdot_tool, 1e-9},
      {"FK frames 1-7, tool", "KDL ChainFkSolverPos_recursive", k.fk, 1e-9},
      {"RNEA tau", "M qdd + C qd + g", s.rnea, 1e-12},
      {"C + C^T", "dM/dt, dual numbers (exact)", s.skew_exact, 1e-12},
      {"C + C^T", "dM/dt, central difference", s.skew, 1e-8},
      {"Jdot tool tip, wrist", "dJ/dt, dual numbers (exact)", s.jdot_exact, 1e-12},
      {"Jdot tool tip", "dJ/dt, central difference", s.jdot_fd_tool, 1e-8},
      {"Jdot wrist", "dJ/dt, central difference", s.jdot_fd_wrist, 1e-8},
      {"Jdot qd (direct)", "Jdot * qd", s.jdot_qd_consistency, 1e-12},
  };
  std::printf("Model checks: %d random states (seed %llu) within the joint limits, KDL built from %s\n", states,
              seed, params.c_str());
  std::printf("error = max_ij |A_ij - B_ij| / max(1, ||B||_F)\n\n");
  std::printf("%-22s %-34s %12s %10s  %s\n", "quantity", "reference", "max error", "bound", "");
  bool ok = true;
  for (const Row& r : rows) {
    const bool pass = r.worst <= r.bound;
    ok = ok && pass;
    std::printf("%-22s %-34s %12.3e %10.0e  %s\n", r.quantity, r.reference, r.worst, r.bound, pass ? "ok" : "FAIL");
  }
  std::printf("\n%s\n", ok ? "all model checks pass" : "MODEL CHECKS FAILED");
  return ok ? 0 : 1;
}
