#pragma once
// Pieces of the control law that do not depend on the task kinds: the orientation
// error of eq. 25, the torque contribution of one main level (eq. 19), the
// null-space term (eq. 26 in eq. 19) and the section 5.4 joint impedance.
#include <Eigen/Geometry>

#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/projection.hpp"

namespace lwrctl::firmware {

// eps_de of eq. 25: vector part of the unit quaternion of R_d R_e^T (base frame),
// taking the representative with eta >= 0 (the shortest rotation), which avoids the
// unstable antipodal equilibrium eta_de = -1 of section 4.2.2.
[[nodiscard]] inline Vec3 orientation_error(const Mat3& R_d, const Mat3& R_e) noexcept {
  const Mat3 Rde = R_d * R_e.transpose();
  Eigen::Quaterniond quat(Rde);
  if (quat.w() < 0.0) quat.coeffs() = -quat.coeffs();
  return quat.vec();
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
//     = Jbar_r^T [ -(mu_r + B_r) nu + Z K_r,p q~ - Lambda_r dJbar_r/dt qd ],
// nu = Jbar_r qd, mu_r = Z C Z^T - Lambda_r dJbar_r/dt Z^T (n_r x n_r matrix, so that
// dLambda_r/dt = mu_r + mu_r^T), B_r = Z D Z^T, Lambda_r = Z M Z^T. Written with the
// joint-space D and K_r,p, the result is the same for every basis Z.
template <int Nr>
void add_null_space_torque(const NullLevelWork<Nr>& n, const Mat7& C, const Vec7& qd,
                           const Vec7& q_err, const NullSpaceConfig& cfg, Vec7& tau) noexcept {
  const Mat<Nr, 1> nu = n.Jbar * qd;
  const Vec7 Ztnu = n.Z.transpose() * nu;
  Mat<Nr, 1> f = n.Z * (C * Ztnu);                      // Z C Z^T nu
  f.noalias() -= n.Lambda * (n.Jbar_dot * Ztnu);        // - Lambda_r dJbar_r/dt Z^T nu
  f.noalias() += n.Z * cfg.damping.cwiseProduct(Ztnu);  // + B_r nu
  Mat<Nr, 1> fn = -f;
  fn.noalias() += n.Z * cfg.stiffness.cwiseProduct(q_err);  // + Z K_r,p q~
  fn.noalias() -= n.Lambda * (n.Jbar_dot * qd);             // - Lambda_r dJbar_r/dt qd
  tau.noalias() += n.Jbar.transpose() * fn;
}

// Section 5.4: Z_{r-1} = I in eq. 26 (nu = qd, Lambda_r = M, mu_r = C, Jbar_r = I) and
// no main tasks in eq. 19: tau = K (q_anchor - q) - D qd + J_f^T f_f + g (C qd cancels).
[[nodiscard]] inline Vec7 joint_impedance_torque(const FallbackConfig& cfg, const Vec7& q_anchor,
                                                 const Vec7& q, const Vec7& qd,
                                                 const Vec7& gravity_and_contact) noexcept {
  return cfg.stiffness.cwiseProduct(q_anchor - q) - cfg.damping.cwiseProduct(qd) +
         gravity_and_contact;
}

}  // namespace lwrctl::firmware
