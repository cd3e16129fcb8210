#pragma once
// Plausibility of the joint measurements (issue 18): q and qd are two separate channels
// per joint (an encoder and a velocity measurement), each checked against what the other
// channel and a one-cycle prediction from the previous state say; only a channel found
// implausible is replaced, by the prediction, never a good channel by a worse one.
// docs/controller.md, "Sensing", has the derivation and what this cannot catch.
//
// Per joint j, with the values used in the previous cycle (q^, v^) and the model's
// acceleration a over the elapsed interval (M^-1 (tau_held + r - C qd - g - J_f^T f_f),
// the observer's estimate included so that a push already seen is predicted):
//   v_pred = v^ + (a + d) dt, d a learned acceleration bias: the low pass (time constant
//     bias_time) of the accepted velocities' innovations (the model error the observer
//     has not absorbed yet; a rejected sample teaches it nothing);
//   velocity channel: |qd - v_pred| <= g_v,
//     g_v = n 1.5 sigma_qd + dt (w_j + |a - a_(k-D)|),  w_j = sum_i |M^-1_ji| t_i
//     (1.5 sigma: the noise of qd, of v^ and of d),
//     i.e. the measurement noise plus the acceleration an unmodelled torque of at most
//     t = unmodelled_torque (model error, friction, a change of external torque the
//     observer has not seen yet) can add, plus the change of the model acceleration
//     over the design delay D (a late sensor sees an older acceleration);
//   position channel, against the measured velocity: q - q^ in [min, max](v^, qd) dt
//     +- (g_q + w_j dt^2 / 2), g_q = n sqrt(2) sigma_q + resolution (the displacement of a
//     motion whose velocity changes monotonically over the cycle lies between v^ dt and
//     qd dt, for any integration scheme of a plant or a sensor; an acceleration that
//     changes within the cycle by up to w_j moves it by up to w_j dt^2 / 2 beyond);
//   position channel, against the prediction: |q - q^ - (v^ + v_pred)/2 dt| <= g_q + g_v dt / 2
//     (an unmodelled acceleration that fails the velocity gate moves the position by more
//     than g_v dt / 2: with a noiseless encoder a real motion never looks like a glitch).
// Decision:
//   velocity plausible, position consistent with it  -> both measured values
//   velocity plausible, position not                 -> position glitch: q = q^ + (v^ + qd)/2 dt
//   velocity implausible, position fits the prediction -> velocity glitch: qd = v_pred
//     (unless the positions since the first replaced sample have left the predicted path:
//     then the motion is real, both measured values are taken again)
//   velocity implausible, position fits only the measured velocity -> real unmodelled
//     motion (an impact): both measured values
//   neither                                          -> both replaced by the prediction
// A joint whose channel is replaced for max_replaced_cycles consecutive cycles has a broken
// sensor: the controller goes to the safe hold.
#include "lwrctl/firmware/cholesky.hpp"
#include <array>
#include <cstdint>

#include "lwrctl/firmware/task_stack.hpp"

namespace lwrctl::firmware {

// The stated sensor model (Config::sensing). The defaults are the robustness study's
// design region (docs/results.md): encoders of 2^16 counts per revolution or finer, q
// noise up to 2e-4 rad and qd noise up to 2e-2 rad/s (standard deviations).
struct SensorModel {
  bool plausibility = true;  // off: q and qd used as measured (a benchmark cycling through
                             // stored states, a comparison with a reference law)
  double encoder_counts_per_rev = 65536.0;  // resolution 2 pi / counts [rad]; 0: negligible
  double q_noise = 2e-4;                    // [rad], standard deviation
  double qd_noise = 2e-2;                   // [rad/s], standard deviation
  double gate_sigmas = 5.0;                 // n: a channel beyond n sigma is implausible
  // Torque per joint that the one-cycle prediction may miss [N m] (t above): the change of
  // the unmodelled torque (model error, friction, an external torque the observer and the
  // bias have not followed yet) within a few cycles. A real change beyond it (an impact) is
  // recognised by the positions moving with the measured velocity.
  Vec7 unmodelled_torque = (Vec7() << 2, 2, 1, 1, 0.2, 0.1, 0.1).finished();
  int prediction_delay_cycles = 2;  // D above (the loop design's delay)
  double bias_time = 5e-3;          // [s] time constant of the learned bias d
  int max_replaced_cycles = 10;     // consecutive replaced samples of one channel: broken
  // The force sensor: its bias is taken at start() (the tool must be free then), and a
  // larger |f0| than force_bias_limit makes start() refuse (kInvalidInput).
  bool tare_force_at_start = false;
  double force_bias_limit = 2.0;  // [N]
};

// Preallocated state of the plausibility check (one per controller).
struct SensingState {
  bool valid = false;       // q^, v^ hold a previous cycle (false: accept the next one)
  bool have_accel = false;  // `accel` is the prediction of the coming interval
  Vec7 q_used = Vec7::Zero();
  Vec7 qd_used = Vec7::Zero();
  Vec7 accel = Vec7::Zero();  // model acceleration over the coming interval [rad/s^2]
  // Model accelerations of earlier cycles (ring of prediction_delay_cycles).
  std::array<Vec7, 4> accel_history{};
  int history_size = 0;
  int history_next = 0;
  // |M^-1| refreshed one column per cycle, and w = |M^-1| t.
  Mat7 inverse_inertia_abs = Mat7::Zero();
  Vec7 unmodelled_acceleration = Vec7::Zero();  // w [rad/s^2]
  int next_column = 0;
  // Runs of replaced samples per joint.
  std::array<int, 7> velocity_run{};
  std::array<int, 7> position_run{};
  Vec7 bias = Vec7::Zero();         // d [rad/s^2]
  Vec7 path_start = Vec7::Zero();   // q^ before a joint's first replaced velocity
  Vec7 path_length = Vec7::Zero();  // sum of the replaced run's displacements
};

// What the check found in one cycle (bit j = joint j+1).
struct SensingResult {
  std::uint8_t q_replaced = 0;
  std::uint8_t qd_replaced = 0;
  std::uint8_t broken = 0;  // a channel replaced for max_replaced_cycles
};

// g_q above: the largest disagreement of a position with the displacement band that noise
// and resolution explain [rad].
[[nodiscard]] double position_gate(const SensorModel& m) noexcept;

// Forget the previous cycle (after start(), a safe hold, stale data): the next
// measurements are taken as they are.
void sensing_reset(SensingState& s) noexcept;

// Sets |M^-1| completely (start()) from the factor of M.
void sensing_set_inertia(const SensorModel& m, SensingState& s,
                         const Cholesky<7>& M_factor) noexcept;

// One cycle's check: writes the values to use into s.q_used / s.qd_used.
[[nodiscard]] SensingResult sensing_check(const SensorModel& m, SensingState& s, const Vec7& q,
                                          const Vec7& qd, double dt) noexcept;

// After the cycle's torque: the model acceleration of the coming interval,
// a = M^-1 (tau + r - C qd - g - J_f^T f_f) = M^-1 (tau + r + bias_torque) with
// bias_torque = -(C qd + g + J_f^T f_f); refreshes one column of |M^-1|.
void sensing_predict(const SensorModel& m, SensingState& s, const Cholesky<7>& M_factor,
                     const Vec7& tau, const Vec7& r, const Vec7& bias_torque) noexcept;

}  // namespace lwrctl::firmware
