#pragma once
// Model facade of the LWR4 (docs/architecture.md, "Model facade"): immutable Params,
// a preallocated Workspace and free functions that call the generated code in
// model/gen/. Every function is fixed-size, branch-free on the state and heap-free.
#include <array>

#include "lwrctl/model/types.hpp"

namespace lwrctl::model {

struct Params {  // immutable after construction; from the generated constants
  Vec7 q_min, q_max, qd_max, tau_max;  // rad, rad/s, N m
  Vec3 tool_tip_in_flange;             // m, flange frame
  Vec3 gravity;                        // m/s^2, base frame
};

// The parameter set baked into model/gen/ from model/lwr4.json.
[[nodiscard]] Params nominal_params();

struct Pose {
  Mat3 R;
  Vec3 p;
};

// Written by the update functions; read by everything else. The generated code writes it in
// place through references to its fields (model/bridge/lwrctl/model/gen_state.hpp, the only
// place that knows which field is which generated member), so these names are the facade's own.
struct Workspace {
  Vec7 q, qd;
  std::array<Pose, kNumFrames> frame;  // index = Frame: link 1..7 frames and the tool tip, base frame
  Mat7 M;                              // inertia, SPD
  Mat7 C;                              // Christoffel Coriolis matrix: dM/dt = C + C^T
  Vec7 g;                              // gravity torque

  // Internal (written by update_kinematics / update_dynamics).
  Vec7 sin_q, cos_q;        // sincos of q, computed once per cycle
  Vec3 tool_tip_in_flange;  // Params::tool_tip_in_flange of the last update (Frame::kTool)
  // Base-frame velocity terms of DH frames 1..7 (index = link - 1), valid after
  // update_dynamics: angular velocity and origin velocity. (The bias accelerations at zero
  // joint acceleration, which only point_jacobian_dot_qd needs, are that function's own
  // recursion: the cycle does not form them.)
  std::array<Vec3, kNumJoints> omega, vel;
};

// FK only: ws.q, sin/cos and ws.frame.
void update_kinematics(const Params&, Workspace&, const Vec7& q);
// FK, M, C, g and the velocity terms that the Jacobian derivatives need.
void update_dynamics(const Params&, Workspace&, const Vec7& q, const Vec7& qd);

// Geometric Jacobian (base frame, rows 0-2 linear, 3-5 angular) of the point `offset`
// (coordinates in `frame`) rigidly attached to `frame`. Needs update_kinematics.
void point_jacobian(const Workspace&, Frame, const Vec3& offset, Mat67& J);
// Its time derivative along ws.qd (after update_dynamics); Jdot * qd is the bias acceleration.
void point_jacobian_dot(const Workspace&, Frame, const Vec3& offset, Mat67& Jdot);
// Jdot * qd of the same point directly (cheaper than forming Jdot), after update_dynamics.
void point_jacobian_dot_qd(const Workspace&, Frame, const Vec3& offset, Vec6& jdot_qd);
// The controller's two task points in one call (after update_dynamics): J and Jdot of the
// tool tip (the origin of Frame::kTool) and of the wrist point (the origin of Frame::kWrist),
// the same as point_jacobian / point_jacobian_dot of those points, from one generated program
// that shares their common terms (about a fifth fewer operations than the four calls).
void task_point_jacobians(const Workspace&, Mat67& J_tip, Mat67& Jdot_tip, Mat67& J_wrist,
                          Mat67& Jdot_wrist);
// Base-frame position of the point `offset` attached to `frame`.
[[nodiscard]] Vec3 point_position(const Workspace&, Frame, const Vec3& offset);

// Recursive Newton-Euler: tau = M(q) qdd + C(q, qd) qd + g(q). Also updates ws.q, ws.qd
// and sin/cos (not the other workspace terms).
void inverse_dynamics(const Params&, Workspace&, const Vec7& q, const Vec7& qd, const Vec7& qdd,
                      Vec7& tau);

}  // namespace lwrctl::model
