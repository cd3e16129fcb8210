#pragma once
// Generalized-momentum observer, eq. 21 (De Luca), in two discretizations.
//
//   r(t) = K_obs [ p(t) - int_0^t (tau + C^T qd - g - J_f^T f_f + r) ds ],  p = M qd,
//   dr/dt = -K_obs r - K_obs tau_ext  (eq. 22), so r -> -tau_ext.
//
// Ordering of one cycle k (reply to reviewers, Algorithm 1): the controller uses
// r_{k-1}; the torque tau_k it has just computed (and will apply) enters the integral
// of cycle k; then r_k is formed from p_k = M(q_k) qd_k.
//
// Euler (Algorithm 1):  I_k = I_{k-1} + (w_k + r_{k-1}) dt,  r_k = K (p_k - I_k),
//   with w = tau + C^T qd - g - J_f^T f_f. Discrete pole 1 - K dt.
// Trapezoid (reply eq. II, derived again because the printed eq. III is garbled):
//   I_k = I_{k-1} + (w_k + r_k + w_{k-1} + r_{k-1}) dt / 2,  r_k = K (p_k - I_k)
//   => r_k = K (p_k - I_{k-1} - (w_k + w_{k-1} + r_{k-1}) dt / 2) / (1 + K dt / 2),
//   then I_k as above. Discrete pole (1 - K dt/2) / (1 + K dt/2). The first cycle after
//   start() has no w_{k-1} and uses w_{k-1} = w_k.
// K_obs is diagonal, so the division is per joint.
#include "lwrctl/firmware/config.hpp"

namespace lwrctl::firmware {

struct MomentumObserver {
  Vec7 integral = Vec7::Zero();  // I_k
  Vec7 r = Vec7::Zero();         // r_k
  Vec7 w_prev = Vec7::Zero();    // w_{k-1} (trapezoid)
  bool have_prev = false;
};

// p(0) = M(q0) qd0 and r(0) = 0 (so I_0 = p(0)); Algorithm 1 is the case qd0 = 0.
inline void observer_start(MomentumObserver& o, const Mat7& M, const Vec7& qd0) noexcept {
  o.integral.noalias() = M * qd0;
  o.r.setZero();
  o.w_prev.setZero();
  o.have_prev = false;
}

// One update. p = M(q_k) qd_k; w = tau_k + C^T qd_k - g_k - J_f^T f_f,k.
inline void observer_update(const ObserverConfig& cfg, MomentumObserver& o, const Vec7& p,
                            const Vec7& w, double dt) noexcept {
  const auto& K = cfg.gain;
  if (cfg.discretization == ObserverDiscretization::kEuler) {
    o.integral += (w + o.r) * dt;
    o.r = K.cwiseProduct(p - o.integral);
  } else {
    const Vec7 w_prev = o.have_prev ? o.w_prev : w;
    const Vec7 partial = o.integral + (w + w_prev + o.r) * (0.5 * dt);
    const Vec7 r_new =
        (K.cwiseProduct(p - partial)).cwiseQuotient((Vec7::Ones() + K * (0.5 * dt)));
    o.integral = partial + r_new * (0.5 * dt);
    o.r = r_new;
    o.w_prev = w;
    o.have_prev = true;
  }
}

}  // namespace lwrctl::firmware
