#pragma once
// The model itself as the plant (issue 3, "closed loop on the model"): eq. 1,
//   M qdd + C qd + g = tau - tau_ext - J_f^T f_f,
// integrated with RK4 at the control period with the torque held (zero-order hold),
// a constant known tau_ext, and an optional spring-damper platform under the tool
// tip (eq. 40): f_f = K_env (z - z0) + C_env zdot while z < z0 (never pulling).
#include <Eigen/Cholesky>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::test {

using firmware::Mat67;
using firmware::Vec3;
using firmware::Vec7;

struct Plant {
  model::Params params = model::nominal_params();
  model::Workspace ws{};
  Vec7 q = Vec7::Zero();
  Vec7 qd = Vec7::Zero();
  Vec7 tau_ext = Vec7::Zero();
  bool platform = false;
  double z0 = 0.0, k_env = 5000.0, c_env = 50.0;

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

  Vec7 accel(const Vec7& qq, const Vec7& qqd, const Vec7& tau) {
    const Vec3 f = tip_force(qq, qqd);
    model::update_dynamics(params, ws, qq, qqd);
    Mat67 J;
    model::point_jacobian(ws, model::Frame::kTool, Vec3::Zero(), J);
    const Vec7 rhs = tau - tau_ext - J.topRows<3>().transpose() * f - ws.C * qqd - ws.g;
    return ws.M.llt().solve(rhs);
  }

  void step(const Vec7& tau, double dt) {
    const Vec7 k1v = accel(q, qd, tau), k1q = qd;
    const Vec7 k2v = accel(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tau), k2q = qd + 0.5 * dt * k1v;
    const Vec7 k3v = accel(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tau), k3q = qd + 0.5 * dt * k2v;
    const Vec7 k4v = accel(q + dt * k3q, qd + dt * k3v, tau), k4q = qd + dt * k3v;
    q += dt / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q);
    qd += dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
  }

  // tau_ext of a push F (world frame) at the origin of `frame`: tau_ext = -J_c^T F
  // (docs/architecture.md), evaluated at the current q and then held constant.
  Vec7 push_torque(model::Frame frame, const Vec3& F) {
    model::update_kinematics(params, ws, q);
    Mat67 J;
    model::point_jacobian(ws, frame, Vec3::Zero(), J);
    return -J.topRows<3>().transpose() * F;
  }
};

}  // namespace lwrctl::test
