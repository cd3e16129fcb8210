#pragma once
// Generalized-momentum observer, eq. 21 (De Luca), in two discretizations.
//
//   r(t) = K_obs [ p(t) - int_0^t (tau + C^T qd - g - J_f^T f_f + r) ds ],  p = M qd,
//   dr/dt = -K_obs r - K_obs tau_ext  (eq. 22), so r -> -tau_ext.
//
// Cycle k measures (q_k, qd_k); the controller computes tau_k with r_{k-1}
// (Algorithm 1 of the reply to reviewers), then the observer integrates over the
// interval [t_{k-1}, t_k] and forms r_k = K (p_k - I_k). The integrand is split into
// the torque over the interval, tau_int, and the state terms b = C^T qd - g - J_f^T f_f:
//
// Euler (Algorithm 1):  I_k = I_{k-1} + (tau_int + b_k + r_{k-1}) dt.
//   Discrete pole 1 - K dt.
// Trapezoid (reply eq. II, derived again because the printed eq. III is garbled):
//   I_k = I_{k-1} + (tau_int + (b_k + b_{k-1})/2 + (r_k + r_{k-1})/2) dt, r_k = K (p_k - I_k)
//   => r_k = K (p_k - I_{k-1} - (tau_int + (b_k + b_{k-1})/2 + r_{k-1}/2) dt) / (1 + K dt/2).
//   Discrete pole (1 - K dt/2) / (1 + K dt/2). The first cycle after start() uses b_{k-1} = b_k.
//
// Which torque is tau_int (ObserverTorqueTiming):
//   kHeld (default): tau_{k-1}, the torque actually held on the arm over [t_{k-1}, t_k]
//     (zero-order hold); the observer is then independent of how fast the controller's
//     torque changes, and its step response is first order with the discrete pole.
//   kAlgorithm1: Algorithm 1 literally: tau_k (computed now, applied only during the
//     next interval) for Euler, (tau_k + tau_{k-1})/2 for the trapezoid (eq. II as
//     printed). The error (tau_k - tau_{k-1}) dt per cycle couples the residual to the
//     controller: a reacting controller shortens the apparent time constant by several %.
// K_obs is diagonal, so the division is per joint.
#include "lwrctl/firmware/config.hpp"

namespace lwrctl::firmware {

struct MomentumObserver {
  Vec7 integral = Vec7::Zero();  // I_k
  Vec7 r = Vec7::Zero();         // r_k
  Vec7 b_prev = Vec7::Zero();    // b_{k-1} (trapezoid)
  bool have_prev = false;
};

// p(0) = M(q0) qd0 and r(0) = 0 (so I_0 = p(0)); Algorithm 1 is the case qd0 = 0.
inline void observer_start(MomentumObserver& o, const Mat7& M, const Vec7& qd0) noexcept {
  o.integral.noalias() = M * qd0;
  o.r.setZero();
  o.b_prev.setZero();
  o.have_prev = false;
}

// After cycles without valid measurements: re-anchor the integral at the momentum p so
// that r continues from its last value (I = p - K^-1 r) instead of jumping.
inline void observer_reanchor(const ObserverConfig& cfg, MomentumObserver& o,
                              const Vec7& p) noexcept {
  o.integral = p - o.r.cwiseQuotient(cfg.gain);
  o.have_prev = false;
}

// One update. p = M(q_k) qd_k; tau_int = torque over the interval (see above);
// b = C^T qd_k - g_k - J_f^T f_f,k.
inline void observer_update(const ObserverConfig& cfg, MomentumObserver& o, const Vec7& p,
                            const Vec7& tau_int, const Vec7& b, double dt) noexcept {
  const auto& K = cfg.gain;
  if (cfg.discretization == ObserverDiscretization::kEuler) {
    o.integral += (tau_int + b + o.r) * dt;
    o.r = K.cwiseProduct(p - o.integral);
  } else {
    const Vec7 b_prev = o.have_prev ? o.b_prev : b;
    const Vec7 partial = o.integral + (tau_int + 0.5 * (b + b_prev) + 0.5 * o.r) * dt;
    const Vec7 r_new =
        (K.cwiseProduct(p - partial)).cwiseQuotient(Vec7::Ones() + K * (0.5 * dt));
    o.integral = partial + r_new * (0.5 * dt);
    o.r = r_new;
  }
  o.b_prev = b;
  o.have_prev = true;
}

}  // namespace lwrctl::firmware
