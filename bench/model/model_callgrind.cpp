// Callgrind driver: N calls of the model's cycle set on N different seeded random states.
//   lwrctl_model_callgrind N SEED
// bench/model/callgrind.sh toggles collection on the two extern "C" functions below, so the
// instruction counts are those of the calls alone (no set-up, no state generation).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "lwr4_gen.hpp"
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
// the generated straight-line code only, which must cost the same for every state.
extern "C" __attribute__((noinline)) void lwrctl_model_cycle_generated(const model::Params& p, Cycle& c) {
  model::gen::dynamics<double>(c.ws, p.gravity);
  model::Vec3 tip = p.tool_tip_in_flange;
  model::gen::point_jacobian_7<double>(c.ws, tip, c.Jt);
  model::gen::point_jacobian_5<double>(c.ws, model::Vec3::Zero(), c.Jw);
  model::gen::point_jacobian_dot_qd_7<double>(c.ws, tip, c.bt);
  model::gen::point_jacobian_dot_qd_5<double>(c.ws, model::Vec3::Zero(), c.bw);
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
  double sink = 0.0;
  for (long k = 0; k < n; ++k) {
    model::Vec7 q, qd;
    for (Eigen::Index i = 0; i < 7; ++i) q(i) = u(rng) * p.q_max(i);
    for (Eigen::Index i = 0; i < 7; ++i) qd(i) = u(rng) * p.qd_max(i);
    lwrctl_model_cycle_set(p, c, q, qd);
    lwrctl_model_cycle_generated(p, c);
    sink += c.ws.M(0, 0) + c.ws.C(1, 2) + c.Jt(0, 1) + c.bw(2);
  }
  std::printf("%ld calls, checksum %.6f\n", n, sink);
  return 0;
}
