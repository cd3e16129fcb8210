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
//
// The estimator (SensorModel::estimator; off: the values above are what the cycle uses, the
// paper's law on its sensors): per joint a steady-state Kalman filter of x = (q, qd) on the
// same one-cycle model, x- = (q^ + v^ dt + a dt^2/2, v^ + a dt), a the model acceleration
// above (without the bias d), white acceleration process noise sigma_a,j = s w_j / n (w_j
// of the configuration q_d, s = estimator_process_scale; the unmodelled torque t is read as
// an n-sigma bound), measurements q (variance sigma_q^2 + resolution^2 / 12) and qd (sigma_qd^2).
// The gains are the steady state of the Riccati recursion, computed once by configure().
// A channel the check above replaced is not a measurement: the filter updates with the other
// channel only (the gain of the steady prior for that channel), or predicts only, so a
// rejected sample never reaches the torque law or the observer's momentum, as a step or at
// all. The estimate (q^_kf, v^_kf) is what the cycle uses; the check keeps its own state.
#include <array>
#include <cstdint>

#include "lwrctl/firmware/cholesky.hpp"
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
  // The velocity estimator (above): off (default) uses the checked measurements as they are.
  bool estimator = false;
  double estimator_process_scale = 1.0;  // s above (0.01-100)
  // The filtered q replaces the checked q as well (false: only qd is the filter's).
  bool estimator_position = true;
};

// Steady-state gains of one joint's filter (estimator_gains()): column 0 multiplies the
// position innovation, column 1 the velocity innovation; row 0 updates q, row 1 qd.
struct JointEstimatorGains {
  double both[2][2] = {{1, 0}, {0, 1}};  // both channels measured
  double q_only[2] = {1, 0};             // qd replaced: the q channel alone
  double qd_only[2] = {0, 1};            // q replaced: the qd channel alone
};
struct EstimatorGains {
  std::array<JointEstimatorGains, 7> joint{};
  // Exact sensors stated (no noise, negligible resolution): the checked values as they are.
  bool passthrough = true;
};

// The steady state of the filter of one joint: sigma_q, sigma_qd the measurement standard
// deviations, sigma_a the process noise (white acceleration, constant over a cycle), dt the
// cycle. sigma_q = sigma_qd = 0: the measurements as they are. Requires sigma_a > 0 when a
// measurement is noisy.
[[nodiscard]] JointEstimatorGains estimator_gains(double sigma_q, double sigma_qd, double sigma_a,
                                                  double dt) noexcept;

// The gains of every joint from the sensor model at the inertia M (factor) of the
// configuration the arm works about.
[[nodiscard]] EstimatorGains estimator_gains(const SensorModel& m, const Cholesky<7>& M_factor,
                                             double dt) noexcept;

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
  // The estimator's state (SensorModel::estimator).
  bool estimate_valid = false;
  Vec7 q_estimate = Vec7::Zero();
  Vec7 qd_estimate = Vec7::Zero();
};

// What the check found in one cycle (bit j = joint j+1).
struct SensingResult {
  std::uint8_t q_replaced = 0;
  std::uint8_t qd_replaced = 0;
  std::uint8_t broken = 0;  // a channel replaced for max_replaced_cycles
};

// The standard deviation of a q sample: the noise and the encoder's quantization as uniform
// white noise, sqrt(q_noise^2 + resolution^2 / 12) [rad].
[[nodiscard]] double measured_position_sigma(const SensorModel& m) noexcept;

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

// One cycle of the estimator after sensing_check(): q, qd as measured, `found` what the check
// replaced (those channels are not used). Writes s.q_estimate / s.qd_estimate. Without a
// previous estimate (after a reset) it takes the checked values as they are.
void estimator_update(const EstimatorGains& g, SensingState& s, const Vec7& q, const Vec7& qd,
                      const SensingResult& found, double dt) noexcept;

// After the cycle's torque: the model acceleration of the coming interval,
// a = M^-1 (tau + r - C qd - g - J_f^T f_f) = M^-1 (tau + r + bias_torque) with
// bias_torque = -(C qd + g + J_f^T f_f); refreshes one column of |M^-1|.
void sensing_predict(const SensorModel& m, SensingState& s, const Cholesky<7>& M_factor,
                     const Vec7& tau, const Vec7& r, const Vec7& bias_torque) noexcept;

}  // namespace lwrctl::firmware
