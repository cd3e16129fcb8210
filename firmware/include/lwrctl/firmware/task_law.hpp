#pragma once
// Pieces of the control law that do not depend on the task kinds: the orientation
// error of eq. 25, the torque contribution of one main level (eq. 19), the
// null-space term (eq. 26 in eq. 19) and the section 5.4 joint impedance.
#include <Eigen/Geometry>

#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/projection.hpp"

namespace lwrctl::firmware {

// The unit quaternion of R_d R_e^T (base frame), taking the representative with
// eta >= 0 (the shortest rotation), which avoids the unstable antipodal equilibrium
// eta_de = -1 of section 4.2.2. Host code logs it (eta and eps) from here.
[[nodiscard]] inline Eigen::Quaterniond orientation_error_quaternion(const Mat3& R_d,
                                                                     const Mat3& R_e) noexcept {
  Eigen::Quaterniond quat(Mat3(R_d * R_e.transpose()));
  if (quat.w() < 0.0) quat.coeffs() = -quat.coeffs();
  return quat;
}

// eps_de of eq. 25: the vector part of that quaternion.
[[nodiscard]] inline Vec3 orientation_error(const Mat3& R_d, const Mat3& R_e) noexcept {
  return orientation_error_quaternion(R_d, R_e).vec();
}

// eq. 1: the intentional contact force f_f, i.e. the part of the measured tip force
// (robot on environment, base frame) that Config::contact_force names: the force-task
// axes (force_axes, an axis mask), all three components, or none. The rest of the tip
// force is accidental: it belongs to tau_ext and is estimated by the observer.
[[nodiscard]] inline Vec3 intentional_contact_force(ContactForce mode, std::uint8_t force_axes,
                                                    const Vec3& f_tip) noexcept {
  switch (mode) {
    case ContactForce::kFullVector:
      return f_tip;
    case ContactForce::kForceTaskAxes: {
      Vec3 f = Vec3::Zero();
      for (int c = 0; c < 3; ++c)
        if ((force_axes >> c) & 1u) f(c) = f_tip(c);
      return f;
    }
    case ContactForce::kOff:
      break;
  }
  return Vec3::Zero();
}

// What a task's error is measured on: the task points, the tool rotation and the tip force.
struct TaskState {
  Vec3 p_tip = Vec3::Zero();    // tool tip position, base frame [m]
  Vec3 p_wrist = Vec3::Zero();  // wrist point position, base frame [m]
  Mat3 R_tool = Mat3::Identity();
  Vec3 f_tip = Vec3::Zero();  // force the robot applies at the tip, base frame [N]
};

// The error of one task, in the layout of Output::task_error: position (eq. 24):
// x_d - x on the task's axes, 0 elsewhere; orientation (eq. 25): eps_de; force
// (eq. 23): [0] = f~ = f_d - f_f along the task's axis.
[[nodiscard]] inline Vec3 task_error(const TaskSpec& spec, const TaskTarget& target,
                                     const TaskState& s) noexcept {
  Vec3 e = Vec3::Zero();
  switch (spec.kind) {
    case TaskKind::kPosition: {
      const Vec3& x = spec.point == TaskPoint::kToolTip ? s.p_tip : s.p_wrist;
      for (int c = 0; c < 3; ++c)
        if ((spec.axes >> c) & 1u) e(c) = target.x_d(c) - x(c);
      break;
    }
    case TaskKind::kOrientation:
      e = orientation_error(target.R_d, s.R_tool);
      break;
    case TaskKind::kForce:
      for (int c = 0; c < 3; ++c)
        if ((spec.axes >> c) & 1u) e(0) = target.f_d - s.f_tip(c);
      break;
  }
  return e;
}

// eq. 19, one main level: Jbar_i^T Lambda_i (xdd_c,i - dJbar_i/dt qd).
template <int N, int Maug>
void add_level_torque(const LevelWork<N, Maug>& L, const Mat<N, 1>& xdd_c, const Vec7& qd,
                      Vec7& tau) noexcept {
  Mat<N, 1> a = xdd_c;
  a.noalias() -= L.Jbar_dot * qd;
  const Mat<N, 1> f = L.Lambda * a;
  tau.noalias() += L.Jbar.transpose() * f;
}

// Observer compensation of eq. 23-25: -Lambda_i^-1 Jbar_i^#T r, with Lambda_i^-1 =
// A_i + delta^2 I (exactly the matrix that was inverted, also under DLS).
template <int N, int Maug>
[[nodiscard]] Mat<N, 1> observer_compensation(const LevelWork<N, Maug>& L,
                                              const Vec7& r) noexcept {
  const Mat<N, 1> jr = L.Jbar_pinv.transpose() * r;
  return -(L.dls_work.Ad * jr);
}

// Level r: eq. 26 substituted in eq. 19,
//   Jbar_r^T Lambda_r (nu_dot_c - dJbar_r/dt qd)
//     = Jbar_r^T [ -mu_r nu + S (-B_r nu + Z K_r,p q~) - Lambda_r dJbar_r/dt qd ],
// nu = Jbar_r qd, mu_r = Z C Z^T - Lambda_r dJbar_r/dt Z^T (n_r x n_r matrix, so that
// dLambda_r/dt = mu_r + mu_r^T), B_r = Z D Z^T, Lambda_r = Z M Z^T. S = Lambda_r
// Lambda_d^-1 is the gain shaping of the sampled loop (null_space_gain_shaping(); S = I
// is eq. 26 as written). Written with the joint-space D and K_r,p, the result is the
// same for every basis Z.
template <int Nr>
void add_null_space_torque(const NullLevelWork<Nr>& n, const Mat7& C, const Vec7& qd,
                           const Vec7& q_err, const NullSpaceConfig& cfg, const Mat<Nr, Nr>& S,
                           Vec7& tau) noexcept {
  const Mat<Nr, 1> nu = n.Jbar * qd;
  const Vec7 Ztnu = n.Z.transpose() * nu;
  Mat<Nr, 1> f = n.Z * (C * Ztnu);                                 // Z C Z^T nu
  f.noalias() -= n.Lambda * (n.Jbar_dot * Ztnu);                   // - Lambda_r dJbar_r/dt Z^T nu
  Mat<Nr, 1> impedance = n.Z * cfg.stiffness.cwiseProduct(q_err);  // Z K_r,p q~
  impedance.noalias() -= n.Z * cfg.damping.cwiseProduct(Ztnu);     // - B_r nu
  Mat<Nr, 1> fn = -f;
  fn.noalias() += S * impedance;
  fn.noalias() -= n.Lambda * (n.Jbar_dot * qd);  // - Lambda_r dJbar_r/dt qd
  tau.noalias() += n.Jbar.transpose() * fn;
}

// The gain shaping S of the null-space loop at cycle time dt (config.hpp, LoopDesign):
// G = (dt / damping_bound) B_r + (dt^2 / stiffness_bound) K_r on the inertia Lambda_r.
// Returns the smallest factor (1: S = I). design.shaping = false: S = I, eq. 26 as printed.
template <int Nr>
[[nodiscard]] double null_space_gain_shaping(const NullLevelWork<Nr>& n, const NullSpaceConfig& cfg,
                                             const LoopDesign& design, double dt,
                                             Mat<Nr, Nr>& S) noexcept {
  if (!design.shaping) {
    S.setIdentity();
    return 1.0;
  }
  const Vec7 g = (dt / design.damping_bound) * cfg.damping +
                 (dt * dt / design.stiffness_bound) * cfg.stiffness;
  const Mat<Nr, Nr> G = n.Z * g.asDiagonal() * n.Z.transpose();
  const Mat<Nr, Nr> L = n.Lambda_llt.matrixL();
  return linalg::loop_gain_shaping(linalg::view(L), linalg::view(G), linalg::view_out(S));
}

// Section 5.4: Z_{r-1} = I in eq. 26 (nu = qd, Lambda_r = M, mu_r = C, Jbar_r = I) and
// no main tasks in eq. 19: tau = s (K (q_anchor - q) - D qd) + J_f^T f_f + g (C qd
// cancels), with s the per-joint gain factor of the sampled loop (joint_loop_scale).
[[nodiscard]] inline Vec7 joint_impedance_torque(const FallbackConfig& cfg, const Vec7& scale,
                                                 const Vec7& q_anchor, const Vec7& q,
                                                 const Vec7& qd,
                                                 const Vec7& gravity_and_contact) noexcept {
  return scale.cwiseProduct(cfg.stiffness.cwiseProduct(q_anchor - q) -
                            cfg.damping.cwiseProduct(qd)) +
         gravity_and_contact;
}

}  // namespace lwrctl::firmware
