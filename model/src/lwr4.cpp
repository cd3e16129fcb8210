// Facade over the generated LWR4 model (model/gen/lwr4_gen.hpp). Every function here is
// straight-line code on fixed-size data; the only branch is the dispatch on the Frame
// enumerator (never on the state). The generated functions see the workspace only through
// gen_state() (lwrctl/model/gen_state.hpp): references to its fields, no copies.
#include "lwrctl/model/lwr4.hpp"

#include "lwr4_gen.hpp"
#include "lwrctl/model/gen_state.hpp"
#include "lwrctl/model/sincos.hpp"

namespace lwrctl::model {
namespace {

// sin/cos of q once per cycle, branch-free (lwrctl/model/sincos.hpp): libm's calls would be
// about a quarter of the cycle's instructions. The angles go through local arrays padded to 8
// lanes (sincos_n() vectorizes on whole pairs; no aliasing with the workspace to check).
void update_sincos(Workspace& ws, const Vec7& q) {
  ws.q = q;
  double x[8], s[8], c[8];
  for (std::size_t i = 0; i < kNumJoints; ++i)
    x[i] = q(static_cast<Eigen::Index>(i)) + gen::kThetaOffset[i];
  x[7] = 0.0;
  sincos_n(x, s, c);
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    ws.sin_q(k) = s[i];
    ws.cos_q(k) = c[i];
  }
}

void update_tool_frame(const Params& params, Workspace& ws) {
  ws.tool_tip_in_flange = params.tool_tip_in_flange;
  const Pose& flange = ws.frame[index(Frame::kFlange)];
  Pose& tool = ws.frame[index(Frame::kTool)];
  tool.R = flange.R;
  tool.p = flange.p + flange.R * params.tool_tip_in_flange;
}

// The generated functions see the workspace through gen_state()'s references. Compiled out of
// line, a generated body cannot tell that those references are distinct fields (they might
// alias), so it keeps every load ahead of every store and spills; inlined into a function that
// holds `ws` (flatten), they are fixed offsets of ws again and the code is what it was when
// the generated code took the Workspace itself (bench/model/callgrind.sh).
[[gnu::flatten]] void run_kinematics(Workspace& ws) {
  GenState st = gen_state(ws);
  gen::kinematics<double>(st);
}

[[gnu::flatten]] void run_dynamics(Workspace& ws, const Vec3& gravity) {
  GenState st = gen_state(ws);
  gen::dynamics<double>(st, gravity);
}

[[gnu::flatten]] void run_rnea(const Workspace& ws, const Vec7& qdd, const Vec3& gravity,
                               Vec7& tau) {
  gen::rnea<double>(gen_state(ws), qdd, gravity, tau);
}

// The tool frame is the flange frame shifted by the tool tip: a point on it is a point on link 7.
struct LinkPoint {
  std::size_t link;  // 0-based DH frame index 0..6
  Vec3 offset;       // in that frame
};

LinkPoint to_link_point(const Workspace& ws, Frame frame, const Vec3& offset) {
  if (frame == Frame::kTool) return {index(Frame::kFlange), ws.tool_tip_in_flange + offset};
  return {index(frame), offset};
}

}  // namespace

Params nominal_params() {
  Params p{};
  for (Eigen::Index i = 0; i < 7; ++i) {
    const auto k = static_cast<std::size_t>(i);
    p.q_max(i) = gen::kQMax[k];
    p.q_min(i) = -gen::kQMax[k];
    p.qd_max(i) = gen::kQdMax[k];
    p.tau_max(i) = gen::kTauMax[k];
  }
  p.tool_tip_in_flange = Vec3(gen::kToolTipInFlange[0], gen::kToolTipInFlange[1], gen::kToolTipInFlange[2]);
  p.gravity = Vec3(gen::kGravity[0], gen::kGravity[1], gen::kGravity[2]);
  return p;
}

void update_kinematics(const Params& params, Workspace& ws, const Vec7& q) {
  update_sincos(ws, q);
  run_kinematics(ws);
  update_tool_frame(params, ws);
}

void update_dynamics(const Params& params, Workspace& ws, const Vec7& q, const Vec7& qd) {
  update_sincos(ws, q);
  ws.qd = qd;
  run_dynamics(ws, params.gravity);
  update_tool_frame(params, ws);
}

// flatten: the generated point functions inline here, see run_kinematics.
[[gnu::flatten]] void point_jacobian(const Workspace& ws, Frame frame, const Vec3& offset,
                                     Mat67& J) {
  const LinkPoint lp = to_link_point(ws, frame, offset);
  const ConstGenState st = gen_state(ws);
  switch (lp.link) {
    case 0: gen::point_jacobian_1<double>(st, lp.offset, J); break;
    case 1: gen::point_jacobian_2<double>(st, lp.offset, J); break;
    case 2: gen::point_jacobian_3<double>(st, lp.offset, J); break;
    case 3: gen::point_jacobian_4<double>(st, lp.offset, J); break;
    case 4: gen::point_jacobian_5<double>(st, lp.offset, J); break;
    case 5: gen::point_jacobian_6<double>(st, lp.offset, J); break;
    default: gen::point_jacobian_7<double>(st, lp.offset, J); break;
  }
}

[[gnu::flatten]] void point_jacobian_dot(const Workspace& ws, Frame frame, const Vec3& offset,
                                         Mat67& Jdot) {
  const LinkPoint lp = to_link_point(ws, frame, offset);
  const ConstGenState st = gen_state(ws);
  switch (lp.link) {
    case 0: gen::point_jacobian_dot_1<double>(st, lp.offset, Jdot); break;
    case 1: gen::point_jacobian_dot_2<double>(st, lp.offset, Jdot); break;
    case 2: gen::point_jacobian_dot_3<double>(st, lp.offset, Jdot); break;
    case 3: gen::point_jacobian_dot_4<double>(st, lp.offset, Jdot); break;
    case 4: gen::point_jacobian_dot_5<double>(st, lp.offset, Jdot); break;
    case 5: gen::point_jacobian_dot_6<double>(st, lp.offset, Jdot); break;
    default: gen::point_jacobian_dot_7<double>(st, lp.offset, Jdot); break;
  }
}

[[gnu::flatten]] void point_jacobian_dot_qd(const Workspace& ws, Frame frame, const Vec3& offset,
                                            Vec6& jdot_qd) {
  const LinkPoint lp = to_link_point(ws, frame, offset);
  const ConstGenState st = gen_state(ws);
  switch (lp.link) {
    case 0: gen::point_jacobian_dot_qd_1<double>(st, lp.offset, jdot_qd); break;
    case 1: gen::point_jacobian_dot_qd_2<double>(st, lp.offset, jdot_qd); break;
    case 2: gen::point_jacobian_dot_qd_3<double>(st, lp.offset, jdot_qd); break;
    case 3: gen::point_jacobian_dot_qd_4<double>(st, lp.offset, jdot_qd); break;
    case 4: gen::point_jacobian_dot_qd_5<double>(st, lp.offset, jdot_qd); break;
    case 5: gen::point_jacobian_dot_qd_6<double>(st, lp.offset, jdot_qd); break;
    default: gen::point_jacobian_dot_qd_7<double>(st, lp.offset, jdot_qd); break;
  }
}

[[gnu::flatten]] void task_point_jacobians(const Workspace& ws, Mat67& J_tip, Mat67& Jdot_tip,
                                           Mat67& J_wrist, Mat67& Jdot_wrist) {
  static_assert(Frame::kWrist == Frame::kLink5 && Frame::kFlange == Frame::kLink7,
                "gen::task_point_jacobians is generated for DH frames 5 and 7");
  gen::task_point_jacobians<double>(gen_state(ws), ws.tool_tip_in_flange, J_tip, Jdot_tip, J_wrist,
                                    Jdot_wrist);
}

Vec3 point_position(const Workspace& ws, Frame frame, const Vec3& offset) {
  const Pose& f = ws.frame[index(frame)];
  return f.p + f.R * offset;
}

void inverse_dynamics(const Params& params, Workspace& ws, const Vec7& q, const Vec7& qd, const Vec7& qdd,
                      Vec7& tau) {
  update_sincos(ws, q);
  ws.qd = qd;
  run_rnea(ws, qdd, params.gravity, tau);
}

}  // namespace lwrctl::model
