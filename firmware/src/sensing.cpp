// Plausibility of the joint measurements (sensing.hpp), compiled once for every stack.
#include "lwrctl/firmware/sensing.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace lwrctl::firmware {
namespace {

[[nodiscard]] double encoder_resolution(const SensorModel& m) noexcept {
  return m.encoder_counts_per_rev > 0.0 ? 2.0 * std::numbers::pi / m.encoder_counts_per_rev : 0.0;
}

// x within [min(r0, r1) dt - tol, max(r0, r1) dt + tol]: a displacement between those of the
// start and end velocities of the cycle.
[[nodiscard]] bool displacement_between(double x, double r0, double r1, double dt,
                                        double tol) noexcept {
  const double lo = std::min(r0, r1) * dt - tol;
  const double hi = std::max(r0, r1) * dt + tol;
  return x >= lo && x <= hi;
}

[[nodiscard]] std::uint8_t bit(int j) noexcept { return static_cast<std::uint8_t>(1u << j); }

// Column c of |M^-1| from the factor of M.
void refresh_inverse_inertia_column(SensingState& s, const Cholesky<7>& M_factor, int c) noexcept {
  s.inverse_inertia_abs.col(c) = M_factor.solve(Vec7::Unit(c)).cwiseAbs();
}

}  // namespace

double measured_position_sigma(const SensorModel& m) noexcept {
  const double resolution = encoder_resolution(m);
  return std::sqrt(m.q_noise * m.q_noise + resolution * resolution / 12.0);
}

double position_gate(const SensorModel& m) noexcept {
  const double resolution = encoder_resolution(m);
  const double q_sigma = measured_position_sigma(m);
  // 1e-9 rad: rounding of the positions and of the plant's integration.
  return m.gate_sigmas * std::numbers::sqrt2 * q_sigma + resolution + 1e-9;
}

void sensing_reset(SensingState& s) noexcept {
  s.valid = false;
  s.have_accel = false;
  s.history_size = 0;
  s.history_next = 0;
  s.velocity_run.fill(0);
  s.position_run.fill(0);
  s.bias.setZero();
  s.path_length.setZero();
  s.estimate_valid = false;
}

void sensing_set_inertia(const SensorModel& m, SensingState& s,
                         const Cholesky<7>& M_factor) noexcept {
  for (int c = 0; c < 7; ++c) refresh_inverse_inertia_column(s, M_factor, c);
  s.unmodelled_acceleration.noalias() = s.inverse_inertia_abs * m.unmodelled_torque;
  s.next_column = 0;
}

SensingResult sensing_check(const SensorModel& m, SensingState& s, const Vec7& q, const Vec7& qd,
                            double dt) noexcept {
  SensingResult res{};
  if (!m.plausibility || !s.valid) {
    s.q_used = q;
    s.qd_used = qd;
    s.valid = true;
    s.velocity_run.fill(0);
    s.position_run.fill(0);
    return res;
  }
  const double gate_q = position_gate(m);
  const double gate_v_noise = m.gate_sigmas * 1.5 * m.qd_noise;
  const double learn = std::min(1.0, dt / m.bias_time);
  for (int j = 0; j < 7; ++j) {
    const double q_prev = s.q_used(j);
    const double v_prev = s.qd_used(j);
    // Without a prediction (the first cycle after a reset) only the channels' agreement
    // with each other is checked.
    double accel = 0.0, accel_change = 0.0;
    if (s.have_accel) {
      accel = s.accel(j) + s.bias(j);
      for (int h = 0; h < s.history_size; ++h)
        accel_change = std::max(
            accel_change, std::abs(s.accel(j) - s.accel_history[static_cast<std::size_t>(h)](j)));
    }
    const double v_pred = v_prev + accel * dt;
    const double gate_v = gate_v_noise + dt * (s.unmodelled_acceleration(j) + accel_change);
    const double innovation = qd(j) - v_pred;
    const bool v_ok = !s.have_accel || std::abs(innovation) <= gate_v;
    const double dq = q(j) - q_prev;
    // Within a cycle the velocity need not change monotonically: its acceleration may change
    // by what the velocity gate allows, which moves the displacement by up to dt^2 / 2 of it.
    const double gate_q_motion = 0.5 * dt * dt * (s.unmodelled_acceleration(j) + accel_change);
    const bool q_fits_measured =
        displacement_between(dq, v_prev, qd(j), dt, gate_q + gate_q_motion);
    // Against the prediction: the displacement of the predicted motion (constant acceleration
    // over the cycle), within the position noise and half the velocity gate's displacement.
    // An unmodelled acceleration large enough to fail the velocity gate moves the position
    // by more than that (exactly so without noise), so a real motion does not look like a
    // velocity glitch to a noiseless encoder.
    const bool q_fits_predicted =
        std::abs(dq - 0.5 * (v_prev + v_pred) * dt) <= gate_q + 0.5 * gate_v * dt;

    bool replace_q = false, replace_qd = false;
    if (v_ok) {
      replace_q = !q_fits_measured;  // a position glitch: qd agrees with the model, q with neither
    } else if (q_fits_predicted) {
      // q agrees with the model: qd is the suspect, unless the positions since the first
      // replaced velocity have left the path the replaced velocities describe (a real
      // motion the model did not predict; only positions can prove it).
      replace_qd = true;
      if (s.velocity_run[static_cast<std::size_t>(j)] > 0 && q_fits_measured) {
        const double on_path = s.path_start(j) + s.path_length(j) + 0.5 * (v_prev + v_pred) * dt;
        if (std::abs(q(j) - on_path) > gate_q + gate_q_motion) replace_qd = false;
      }
    } else if (!q_fits_measured) {  // else both moved together: a real unmodelled motion
      replace_q = true;
      replace_qd = true;
    }

    const double v_used = replace_qd ? v_pred : qd(j);
    // The bias learns only from accepted velocities: a rejected one (a glitch, or an offset
    // of a broken sensor) must not teach the prediction to follow it.
    if (s.have_accel && !replace_qd) s.bias(j) += learn * innovation / dt;
    s.q_used(j) = replace_q ? q_prev + 0.5 * (v_prev + v_used) * dt : q(j);
    s.qd_used(j) = v_used;
    auto& vrun = s.velocity_run[static_cast<std::size_t>(j)];
    auto& qrun = s.position_run[static_cast<std::size_t>(j)];
    if (replace_qd) {
      if (vrun == 0) {
        s.path_start(j) = q_prev;
        s.path_length(j) = 0.0;
      }
      s.path_length(j) += 0.5 * (v_prev + v_used) * dt;
      ++vrun;
      res.qd_replaced = static_cast<std::uint8_t>(res.qd_replaced | bit(j));
    } else {
      vrun = 0;
    }
    if (replace_q) {
      ++qrun;
      res.q_replaced = static_cast<std::uint8_t>(res.q_replaced | bit(j));
    } else {
      qrun = 0;
    }
    if (vrun >= m.max_replaced_cycles || qrun >= m.max_replaced_cycles)
      res.broken = static_cast<std::uint8_t>(res.broken | bit(j));
  }
  return res;
}

JointEstimatorGains estimator_gains(double sigma_q, double sigma_qd, double sigma_a,
                                    double dt) noexcept {
  JointEstimatorGains g{};
  if (sigma_q <= 0.0 && sigma_qd <= 0.0) return g;  // exact measurements: take them
  // x = (q, qd), F = [1 dt; 0 1], process noise G sigma_a^2 G^T with G = (dt^2/2, dt)
  // (white acceleration held over the cycle), H = I, R = diag(sigma_q^2, sigma_qd^2).
  // The prior covariance P- is iterated to its fixed point (the filter's time constant is
  // at most a few hundred cycles for any accepted model, so 200000 iterations are ample).
  const double rq = sigma_q * sigma_q, rv = sigma_qd * sigma_qd;
  const double qa = sigma_a * sigma_a;
  const double g0 = 0.5 * dt * dt, g1 = dt;
  double p00 = rq + 1.0, p01 = 0.0, p11 = rv + 1.0;  // P-, a prior wider than any measurement
  double k00 = 0, k01 = 0, k10 = 0, k11 = 0;
  for (int it = 0; it < 200000; ++it) {
    // K = P- (P- + R)^-1 (2x2, symmetric S).
    const double s00 = p00 + rq, s01 = p01, s11 = p11 + rv;
    const double det = s00 * s11 - s01 * s01;
    const double i00 = s11 / det, i01 = -s01 / det, i11 = s00 / det;
    k00 = p00 * i00 + p01 * i01;
    k01 = p00 * i01 + p01 * i11;
    k10 = p01 * i00 + p11 * i01;
    k11 = p01 * i01 + p11 * i11;
    // P+ = (I - K) P-.
    const double a00 = (1.0 - k00) * p00 - k01 * p01;
    const double a01 = (1.0 - k00) * p01 - k01 * p11;
    const double a11 = -k10 * p01 + (1.0 - k11) * p11;
    // P- of the next cycle = F P+ F^T + G qa G^T.
    const double n00 = a00 + 2.0 * dt * a01 + dt * dt * a11 + qa * g0 * g0;
    const double n01 = a01 + dt * a11 + qa * g0 * g1;
    const double n11 = a11 + qa * g1 * g1;
    const double change = std::abs(n00 - p00) / (n00 + 1e-300) +
                          std::abs(n01 - p01) / (std::sqrt(n00 * n11) + 1e-300) +
                          std::abs(n11 - p11) / (n11 + 1e-300);
    p00 = n00;
    p01 = n01;
    p11 = n11;
    if (change < 1e-13) break;
  }
  g.both[0][0] = k00;
  g.both[0][1] = k01;
  g.both[1][0] = k10;
  g.both[1][1] = k11;
  // One channel missing: the gain of the steady prior for the other one alone.
  g.q_only[0] = p00 / (p00 + rq);
  g.q_only[1] = p01 / (p00 + rq);
  g.qd_only[0] = p01 / (p11 + rv);
  g.qd_only[1] = p11 / (p11 + rv);
  return g;
}

EstimatorGains estimator_gains(const SensorModel& m, const Cholesky<7>& M_factor,
                               double dt) noexcept {
  EstimatorGains g{};
  const double sigma_q = measured_position_sigma(m);
  g.passthrough = sigma_q <= 0.0 && m.qd_noise <= 0.0;
  if (g.passthrough) return g;
  const Vec7 w = M_factor.inverse().cwiseAbs() * m.unmodelled_torque;
  for (int j = 0; j < 7; ++j)
    g.joint[static_cast<std::size_t>(j)] =
        estimator_gains(sigma_q, m.qd_noise, m.estimator_process_scale * w(j) / m.gate_sigmas, dt);
  return g;
}

void estimator_update(const EstimatorGains& g, SensingState& s, const Vec7& q, const Vec7& qd,
                      const SensingResult& found, double dt) noexcept {
  if (g.passthrough || !s.estimate_valid) {
    s.q_estimate = s.q_used;
    s.qd_estimate = s.qd_used;
    s.estimate_valid = true;
    return;
  }
  for (int j = 0; j < 7; ++j) {
    const JointEstimatorGains& k = g.joint[static_cast<std::size_t>(j)];
    const double a = s.have_accel ? s.accel(j) : 0.0;
    const double q_prior = s.q_estimate(j) + (s.qd_estimate(j) + 0.5 * a * dt) * dt;
    const double v_prior = s.qd_estimate(j) + a * dt;
    const bool q_ok = (found.q_replaced & bit(j)) == 0;
    const bool v_ok = (found.qd_replaced & bit(j)) == 0;
    const double eq = q(j) - q_prior, ev = qd(j) - v_prior;
    double dq = 0.0, dv = 0.0;
    if (q_ok && v_ok) {
      dq = k.both[0][0] * eq + k.both[0][1] * ev;
      dv = k.both[1][0] * eq + k.both[1][1] * ev;
    } else if (q_ok) {
      dq = k.q_only[0] * eq;
      dv = k.q_only[1] * eq;
    } else if (v_ok) {
      dq = k.qd_only[0] * ev;
      dv = k.qd_only[1] * ev;
    }
    s.q_estimate(j) = q_prior + dq;
    s.qd_estimate(j) = v_prior + dv;
  }
}

void sensing_predict(const SensorModel& m, SensingState& s, const Cholesky<7>& M_factor,
                     const Vec7& tau, const Vec7& r, const Vec7& bias_torque) noexcept {
  if (s.have_accel) {
    const int slots =
        std::clamp(m.prediction_delay_cycles, 0, static_cast<int>(s.accel_history.size()));
    if (slots > 0) {
      s.accel_history[static_cast<std::size_t>(s.history_next)] = s.accel;
      s.history_next = (s.history_next + 1) % slots;
      s.history_size = std::min(s.history_size + 1, slots);
    }
  }
  s.accel = M_factor.solve(Vec7(tau + r + bias_torque));
  s.have_accel = true;
  // One column of |M^-1| per cycle: the gate follows the pose within 7 cycles.
  const int c = s.next_column;
  refresh_inverse_inertia_column(s, M_factor, c);
  s.next_column = (c + 1) % 7;
  s.unmodelled_acceleration.noalias() = s.inverse_inertia_abs * m.unmodelled_torque;
}

}  // namespace lwrctl::firmware
