// Callgrind driver: N calls of the model's cycle set (and of the same set from KDL) on N
// different seeded random states.
//   lwrctl_model_callgrind N SEED
// bench/model/callgrind.sh toggles collection on the two extern "C" functions below, so the
// instruction counts are those of the calls alone (no set-up, no state generation).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainjnttojacdotsolver.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarrayvel.hpp>

#include "kdl_reference.hpp"
#include "lwr4_gen.hpp"
#include "lwrctl/model/gen_state.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace model = lwrctl::model;

struct Cycle {
  model::Workspace ws;
  model::Mat67 Jt, Jw;
  model::Vec6 bt, bw;
};

// The cycle set through the facade: sincos, FK, M, C, g, velocity terms (update_dynamics),
// J of tool tip and wrist, Jdot qd of both.
extern "C" __attribute__((noinline)) void lwrctl_model_cycle_set(const model::Params& p, Cycle& c,
                                                                 const model::Vec7& q, const model::Vec7& qd) {
  model::update_dynamics(p, c.ws, q, qd);
  model::point_jacobian(c.ws, model::Frame::kTool, model::Vec3::Zero(), c.Jt);
  model::point_jacobian(c.ws, model::Frame::kWrist, model::Vec3::Zero(), c.Jw);
  model::point_jacobian_dot_qd(c.ws, model::Frame::kTool, model::Vec3::Zero(), c.bt);
  model::point_jacobian_dot_qd(c.ws, model::Frame::kWrist, model::Vec3::Zero(), c.bw);
}

// The same set without the 7 sin/cos evaluations (libm's cost depends on the argument):
// the generated straight-line code only, which must cost the same for every state. flatten, as
// in model/src/lwr4.cpp: inlined, gen_state()'s references are fixed offsets of c.ws.
extern "C" __attribute__((noinline, flatten)) void lwrctl_model_cycle_generated(const model::Params& p, Cycle& c) {
  model::GenState st = model::gen_state(c.ws);
  model::gen::dynamics<double>(st, p.gravity);
  model::Vec3 tip = p.tool_tip_in_flange;
  model::gen::point_jacobian_7<double>(st, tip, c.Jt);
  model::gen::point_jacobian_5<double>(st, model::Vec3::Zero(), c.Jw);
  model::gen::point_jacobian_dot_qd_7<double>(st, tip, c.bt);
  model::gen::point_jacobian_dot_qd_5<double>(st, model::Vec3::Zero(), c.bw);
}

// The same set from Orocos KDL (C matrix by 14 Coriolis-vector calls, see bench_model.cpp).
struct KdlCycle {
  // KDL's solvers keep references to their chain: the model lives here, declared first.
  explicit KdlCycle(const lwrctl::test::KdlModel& m)
      : kdl(m),
        dyn(kdl.chain, kdl.gravity),
        jt(kdl.chain_tool),
        jw(kdl.chain_wrist),
        jdt(kdl.chain_tool),
        jdw(kdl.chain_wrist) {}
  lwrctl::test::KdlModel kdl;
  KDL::ChainDynParam dyn;
  KDL::ChainJntToJacSolver jt, jw;
  KDL::ChainJntToJacDotSolver jdt, jdw;
  KDL::JntSpaceInertiaMatrix H{7};
  KDL::JntArray q{7}, qd{7}, q5{5}, qd5{5}, g{7}, cp{7}, cm{7}, v{7};
  Eigen::Matrix<double, 7, 7> C;
  KDL::Jacobian Jt{7}, Jw{5};
  KDL::Twist bt, bw;
};

extern "C" __attribute__((noinline)) void lwrctl_kdl_cycle_set(KdlCycle& k) {
  k.dyn.JntToMass(k.q, k.H);
  for (unsigned j = 0; j < 7; ++j) {
    k.v = k.qd;
    k.v(j) += 1.0;
    k.dyn.JntToCoriolis(k.q, k.v, k.cp);
    k.v(j) -= 2.0;
    k.dyn.JntToCoriolis(k.q, k.v, k.cm);
    k.C.col(j) = 0.25 * (k.cp.data - k.cm.data);
  }
  k.dyn.JntToGravity(k.q, k.g);
  k.jt.JntToJac(k.q, k.Jt);
  k.jw.JntToJac(k.q5, k.Jw);
  k.jdt.JntToJacDot(KDL::JntArrayVel(k.q, k.qd), k.bt);
  k.jdw.JntToJacDot(KDL::JntArrayVel(k.q5, k.qd5), k.bw);
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s N SEED\n", argv[0]);
    return 2;
  }
  const long n = std::atol(argv[1]);
  std::mt19937_64 rng(std::strtoull(argv[2], nullptr, 10));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const model::Params p = model::nominal_params();
  static Cycle c;
  static KdlCycle kc(lwrctl::test::load_kdl_model(lwrctl::test::model_params_path()));
  double sink = 0.0;
  for (long k = 0; k < n; ++k) {
    model::Vec7 q, qd;
    for (Eigen::Index i = 0; i < 7; ++i) q(i) = u(rng) * p.q_max(i);
    for (Eigen::Index i = 0; i < 7; ++i) qd(i) = u(rng) * p.qd_max(i);
    lwrctl_model_cycle_set(p, c, q, qd);
    lwrctl_model_cycle_generated(p, c);
    for (unsigned i = 0; i < 7; ++i) {
      kc.q(i) = q(i);
      kc.qd(i) = qd(i);
      if (i < 5) {
        kc.q5(i) = q(i);
        kc.qd5(i) = qd(i);
      }
    }
    lwrctl_kdl_cycle_set(kc);
    sink += c.ws.M(0, 0) + c.ws.C(1, 2) + c.Jt(0, 1) + c.bw(2) - kc.H(0, 0) - kc.C(1, 2);
  }
  std::printf("%ld calls, checksum %.6f\n", n, sink);
  return 0;
}
