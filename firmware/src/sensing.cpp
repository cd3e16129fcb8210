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
void refresh_inverse_inertia_column(SensingState& s, const Cholesky<7>& M_factor,
                                    int c) noexcept {
  s.inverse_inertia_abs.col(c) = M_factor.solve(Vec7::Unit(c)).cwiseAbs();
}

}  // namespace

double position_gate(const SensorModel& m) noexcept {
  const double resolution = encoder_resolution(m);
  const double q_sigma = std::sqrt(m.q_noise * m.q_noise + resolution * resolution / 12.0);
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
