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

// eq. 19, one main level: Jbar_i^T Lambda_i (xdd_c,i - dJbar_i/dt qd), with Lambda_i
// applied by its factor (projection.hpp) and dJbar_i/dt qd from the chain (LevelWork::bias).
template <int N, int Maug, int K>
void add_level_torque(const LevelWork<N, Maug, K>& L, const Mat<N, 1>& xdd_c, Vec7& tau) noexcept {
  const Mat<N, 1> f = L.inertia_factor.solve(Mat<N, 1>(xdd_c - L.bias));
  tau.noalias() += L.Jbar.transpose() * f;
}

// Observer compensation of eq. 23-25: -Lambda_i^-1 Jbar_i^#T r. With Jbar_i^# =
// M^-1 Jbar_i^T Lambda_i (eq. 11) and Lambda_i^-1 = A_i + delta^2 I exactly the matrix
// whose inverse Lambda_i is (also under DLS), this is -Jbar_i M^-1 r: `minv_r` = M^-1 r,
// formed once per cycle for all levels.
template <int N, int Maug, int K>
[[nodiscard]] Mat<N, 1> observer_compensation(const LevelWork<N, Maug, K>& L,
                                              const Vec7& minv_r) noexcept {
  return -(L.Jbar * minv_r);
}

// Level r: eq. 26 substituted in eq. 19,
//   Jbar_r^T Lambda_r (nu_dot_c - dJbar_r/dt qd)
//     = Jbar_r^T [ -mu_r nu + S (-B_r nu + Z K_r,p q~) - Lambda_r dJbar_r/dt qd ],
// nu = Jbar_r qd, mu_r = Z C Z^T - Lambda_r dJbar_r/dt Z^T (n_r x n_r matrix, so that
// dLambda_r/dt = mu_r + mu_r^T), B_r = Z D Z^T, Lambda_r = Z M Z^T. S = Lambda_r
// Lambda_d^-1 is the gain shaping of the sampled loop (null_space_gain_shaping(); S = I
// is eq. 26 as written). Written with the joint-space D and K_r,p, the result is the
// same for every basis Z.
// How it is evaluated (issue 23): the two dJbar_r/dt terms combine into
// Lambda_r dJbar_r/dt v with v = Z^T nu - qd, and Jbar_r v = nu - nu = 0, so with
// Lambda_r dJbar_r/dt = Zdot M + Z Mdot - Lz_dot Jbar_r only (Zdot M + Z Mdot) v remains;
// M v = (Z M)^T nu - M qd. Jbar_r^T x = (Z M)^T Lambda_r^-1 x. qd enters through
// the chain's p.momentum = M qd and `Mdot_qd` = dM/dt qd = C qd + C^T qd. With dM/dt =
// C + C^T the terms - Z C Z^T nu + Z Mdot Z^T nu combine into Z C^T Z^T nu: one 7 x 7
// product.
template <class Stack>
void add_null_space_torque(const Projection<Stack>& p, const Mat7& C, const Vec7& Mdot_qd,
                           const Vec7& q_err, const NullSpaceConfig& cfg,
                           const Mat<Stack::kNullDim, Stack::kNullDim>& S, Vec7& tau) noexcept {
  constexpr int Nr = Stack::kNullDim;
  const NullLevelWork<Nr>& n = p.null;
  const Vec7& momentum = p.momentum;  // M qd
  const Cholesky<Nr>& Lr = n.proj.Lz_factor;
  const Mat<Nr, 1> nu = Lr.solve(Mat<Nr, 1>(n.Z * momentum));
  const Vec7 Ztnu = n.Z.transpose() * nu;
  const Vec7 Mv = n.proj.ZM.transpose() * nu - momentum;
  Vec7 Ct_v = -Mdot_qd;  // (Mdot - C) Z^T nu - Mdot qd
  Ct_v.noalias() += C.transpose() * Ztnu;
  Mat<Nr, 1> impedance = n.Z * (cfg.stiffness.cwiseProduct(q_err) -
                                cfg.damping.cwiseProduct(Ztnu));  // Z K_r,p q~ - B_r nu
  Mat<Nr, 1> fn = S * impedance;
  fn += null_space_zdot_times(p, Mv);  // + Lambda_r dJbar_r/dt (Z^T nu - qd)
  fn.noalias() += n.Z * Ct_v;          // - Z C Z^T nu + Z Mdot (Z^T nu - qd)
  tau.noalias() += n.proj.ZM.transpose() * Lr.solve(fn);
}

// The gain shaping S of the null-space loop at cycle time dt (config.hpp, LoopDesign):
// G = (dt / damping_bound) B_r + (dt^2 / stiffness_bound) K_r on the inertia Lambda_r.
// Returns the smallest factor (1: S = I). design.shaping = false: S = I, eq. 26 as printed.
// The generalized eigenvalues gamma_i of (G, Lambda_r) are >= 0 (G is semi-definite) and
// sum to trace(Lambda_r^-1 G) = sum_j g_j |L^-1 Z e_j|^2, so when that trace is <= 1 no
// mode is light and S = I without the eigen-decomposition.
template <int Nr>
[[nodiscard]] double null_space_gain_shaping(const NullLevelWork<Nr>& n, const NullSpaceConfig& cfg,
                                             const LoopDesign& design, double dt,
                                             Mat<Nr, Nr>& S) noexcept {
  S.setIdentity();
  if (!design.shaping) return 1.0;
  const Vec7 g = (dt / design.damping_bound) * cfg.damping +
                 (dt * dt / design.stiffness_bound) * cfg.stiffness;
  const Cholesky<Nr>& Lr = n.proj.Lz_factor;
  // trace = sum_k (1/p_k) sum_j g_j (U^-1 Z)_kj^2 with Lambda_r = U P U^T: one unit-lower
  // substitution on the rows of Z (n_r x 7) instead of one per column of Z.
  Mat<Nr, 7> Y = n.Z;
  for (int i = 1; i < Nr; ++i)
    for (int j = 0; j < i; ++j) Y.row(i) -= Lr.U(i, j) * Y.row(j);
  const Mat<Nr, 1> row_sums = Y.cwiseAbs2() * g;
  const double trace = row_sums.dot(Lr.inv_pivot);
  if (trace <= 1.0) return 1.0;
  const Mat<Nr, Nr> G = n.Z * g.asDiagonal() * n.Z.transpose();
  const Mat<Nr, Nr> L = Lr.matrixL();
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
