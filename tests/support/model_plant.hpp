#pragma once
// The model itself as the plant (issue 3, "closed loop on the model"): eq. 1,
//   M qdd + C qd + g = tau - tau_ext - J_f^T f_f,
// integrated with RK4 at the control period with the torque held (zero-order hold).
// External torque: a constant known tau_ext, plus optionally a push, a force F (base
// frame) on the origin of a frame during a time window, tau_ext = -J_c^T F with J_c
// evaluated at every RK4 stage (docs/architecture.md). Contact: an optional
// spring-damper platform under the tool tip (eq. 40), f_f = K_env (z - z0) + C_env zdot
// while z < z0 (never pulling).
//
// Shared by the firmware tests (tests/firmware) and the control-cycle states of
// bench/step (closed_loop_states in step_cases.hpp). Fixed size, no heap: it also runs
// inside the zero-heap scopes of the safety test.
#include <Eigen/Cholesky>
#include <algorithm>

#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::test {

struct Plant {
  using Vec3 = model::Vec3;
  using Vec7 = model::Vec7;
  using Mat67 = model::Mat67;

  // A force on the origin of `frame` for begin <= t < end (plant time).
  struct Push {
    model::Frame frame = model::Frame::kLink3;
    Vec3 force = Vec3::Zero();      // base frame [N]
    double begin = 0.0, end = 0.0;  // [s]; begin == end: no push
  };

  model::Params params = model::nominal_params();
  model::Workspace ws{};
  Vec7 q = Vec7::Zero();
  Vec7 qd = Vec7::Zero();
  Vec7 tau_ext = Vec7::Zero();  // constant part of tau_ext
  Push push{};
  double time = 0.0;  // plant time at q, qd [s]; step() advances it
  bool platform = false;
  double z0 = 0.0, k_env = 5000.0, c_env = 50.0;

  // Height of the tool tip at `qq` (e.g. for z0: the platform touching at the start pose).
  double tool_height(const Vec7& qq) {
    model::update_kinematics(params, ws, qq);
    return ws.frame[model::index(model::Frame::kTool)].p.z();
  }
  // A platform touching the tool tip at `qq` (zero force there).
  void place_platform_at(const Vec7& qq) {
    platform = true;
    z0 = tool_height(qq);
  }

  // Force the robot applies to the platform at the tool tip (base frame).
  Vec3 tip_force(const Vec7& qq, const Vec7& qqd) {
    Vec3 f = Vec3::Zero();
    if (!platform) return f;
    model::update_kinematics(params, ws, qq);
    Mat67 J;
    model::point_jacobian(ws, model::Frame::kTool, Vec3::Zero(), J);
    const double z = ws.frame[model::index(model::Frame::kTool)].p.z();
    const double zd = J.row(2).dot(qqd);
    if (z < z0) f.z() = std::min(0.0, k_env * (z - z0) + c_env * zd);
    return f;
  }
  Vec3 tip_force() { return tip_force(q, qd); }

  // tau_ext of the push at (qq, t): -J_c(qq)^T F inside the window, else zero.
  Vec7 push_tau_ext(const Vec7& qq, double t) {
    if (!(t >= push.begin && t < push.end)) return Vec7::Zero();
    model::update_kinematics(params, ws, qq);
    Mat67 J;
    model::point_jacobian(ws, push.frame, Vec3::Zero(), J);
    return -J.topRows<3>().transpose() * push.force;
  }

  Vec7 accel(const Vec7& qq, const Vec7& qqd, const Vec7& tau, double t) {
    const Vec3 f = tip_force(qq, qqd);
    const Vec7 tau_push = push_tau_ext(qq, t);
    model::update_dynamics(params, ws, qq, qqd);
    Mat67 J;
    model::point_jacobian(ws, model::Frame::kTool, Vec3::Zero(), J);
    const Vec7 rhs = tau - tau_ext - tau_push - J.topRows<3>().transpose() * f - ws.C * qqd - ws.g;
    return ws.M.llt().solve(rhs);
  }

  void step(const Vec7& tau, double dt) {
    const double t = time, th = time + 0.5 * dt, t1 = time + dt;
    const Vec7 k1v = accel(q, qd, tau, t), k1q = qd;
    const Vec7 k2v = accel(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tau, th),
               k2q = qd + 0.5 * dt * k1v;
    const Vec7 k3v = accel(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tau, th),
               k3q = qd + 0.5 * dt * k2v;
    const Vec7 k4v = accel(q + dt * k3q, qd + dt * k3v, tau, t1), k4q = qd + dt * k3v;
    q += dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q);
    qd += dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    time = t1;
  }

  // tau_ext of a push F (base frame) at the origin of `frame`: tau_ext = -J_c^T F
  // (docs/architecture.md), evaluated at the current q (to be held constant in tau_ext).
  Vec7 push_torque(model::Frame frame, const Vec3& F) {
    model::update_kinematics(params, ws, q);
    Mat67 J;
    model::point_jacobian(ws, frame, Vec3::Zero(), J);
    return -J.topRows<3>().transpose() * F;
  }
};

}  // namespace lwrctl::test
