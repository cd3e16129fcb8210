#pragma once
// Definitions of Controller<Stack> (included by controller.hpp; the three paper
// cases are instantiated once in firmware/src/controller_case_*.cpp).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/firmware/task_law.hpp"

namespace lwrctl::firmware {

namespace detail {

[[nodiscard]] inline bool finite_nonneg(double v) noexcept { return std::isfinite(v) && v >= 0.0; }
[[nodiscard]] inline bool finite_nonneg(const Vec7& v) noexcept {
  return v.allFinite() && (v.array() >= 0.0).all();
}
[[nodiscard]] inline bool finite_nonneg(const Vec3& v) noexcept {
  return v.allFinite() && (v.array() >= 0.0).all();
}

[[nodiscard]] inline bool is_rotation(const Mat3& R) noexcept {
  if (!R.allFinite()) return false;
  return (R * R.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
         std::abs(R.determinant() - 1.0) < 1e-6;
}

// Targets: kInvalidTarget when not finite (or R_d not a rotation, for every task: a
// stored R_d is a latent orientation target), kTargetOutOfRange when outside the ranges
// of config.hpp (limits) or beyond +-f_max for a force task.
template <class Stack>
[[nodiscard]] Status check_targets(
    const std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)>& t,
    double f_max) noexcept {
  for (std::size_t i = 0; i < t.size(); ++i) {
    const auto& x = t[i];
    if (!x.x_d.allFinite() || !x.xd_d.allFinite() || !x.xdd_d.allFinite() ||
        !std::isfinite(x.f_d) || !is_rotation(x.R_d))
      return Status::kInvalidTarget;
  }
  for (std::size_t i = 0; i < t.size(); ++i) {
    const auto& x = t[i];
    switch (Stack::kTables.tasks[i].kind) {
      case TaskKind::kPosition:
        if (x.x_d.norm() > limits::kMaxTargetDistance ||
            x.xd_d.norm() > limits::kMaxTargetVelocity ||
            x.xdd_d.norm() > limits::kMaxTaskAcceleration)
          return Status::kTargetOutOfRange;
        break;
      case TaskKind::kForce:
        if (std::abs(x.f_d) > f_max) return Status::kTargetOutOfRange;
        break;
      case TaskKind::kOrientation:
        break;
    }
  }
  return Status::kOk;
}

// Gains of the task's own kind against the discrete-time bounds of config.hpp (limits).
[[nodiscard]] inline bool task_gains_in_range(TaskKind kind, const TaskGains& g, double dt,
                                              double f_max) noexcept {
  if (kind == TaskKind::kForce) {
    return g.kf_d * dt <= limits::kMaxDampingTimesDt &&
           g.kf_p * f_max <= limits::kMaxTaskAcceleration &&
           g.force_integral_limit <= 10.0 * f_max &&
           g.kf_i * g.force_integral_limit <= limits::kMaxTaskAcceleration;
  }
  const double kp_max = (limits::kMaxPoleTimesDt / dt) * (limits::kMaxPoleTimesDt / dt);
  return (g.kp.array() <= kp_max).all() &&
         (g.kd.array() * dt <= limits::kMaxDampingTimesDt).all() &&
         (g.kd.array() >= limits::kMinDampingPerStiffness * dt * g.kp.array()).all();
}

[[nodiscard]] inline bool within_joint_limits(const model::Params& p, const Vec7& q) noexcept {
  return (q.array() >= p.q_min.array()).all() && (q.array() <= p.q_max.array()).all();
}

// Joint-space gains (null space, fallback): finite, non-negative, inside the physical
// ranges, and damped enough for the delayed sampled loop (config.hpp, limits).
[[nodiscard]] inline Status joint_gains_check(const Vec7& stiffness, const Vec7& damping,
                                              double dt) noexcept {
  if (!finite_nonneg(stiffness) || !finite_nonneg(damping)) return Status::kInvalidGain;
  if ((stiffness.array() > limits::kMaxJointStiffness).any() ||
      (damping.array() > limits::kMaxJointDamping).any() ||
      (damping.array() < limits::kMinDampingPerStiffness * dt * stiffness.array()).any())
    return Status::kGainOutOfRange;
  return Status::kOk;
}

}  // namespace detail

template <class Stack>
Controller<Stack>::Controller(const model::Params& params) noexcept : params_(params) {}

template <class Stack>
Status Controller<Stack>::configure(const Config<Stack>& c) noexcept {
  // Every check comes before any member changes: a refused configuration leaves the
  // controller as it was (configured and running on the previous one, if it was), so a
  // bad reconfiguration of a running arm does not drop it to zero torque.
  using detail::finite_nonneg;
  const double dt = c.nominal_dt;
  if (!(dt > 0.0 && dt <= limits::kMaxDt)) return Status::kInvalidGain;
  // Safety limits first: the others are judged against f_max.
  const auto& s = c.safety;
  if (!(s.torque_scale > 0.0 && s.torque_scale <= 1.0) ||
      !(s.joint_limit_margin >= 0.0 && s.joint_limit_margin <= limits::kMaxJointLimitMargin) ||
      !(s.q_invalid_margin >= 0.0 && s.q_invalid_margin <= limits::kMaxQInvalidMargin) ||
      !(s.qd_invalid_factor >= 1.0 && s.qd_invalid_factor <= limits::kMaxQdInvalidFactor) ||
      !(s.f_max > 0.0 && s.f_max <= limits::kMaxForce) ||
      !(s.dt_max >= dt && s.dt_max <= limits::kMaxDt) ||
      !(s.brake_time >= dt / limits::kLoopDampingBound && s.brake_time <= 10.0) ||
      !(s.stale_hold_cycles >= 0 && s.stale_hold_cycles <= 10) ||
      !(s.stale_fault_cycles > s.stale_hold_cycles && s.stale_fault_cycles <= 1000))
    return Status::kInvalidSafetyLimit;
  {  // The stated sensor model (sensing.hpp).
    const SensorModel& m = c.sensing;
    if (!(m.encoder_counts_per_rev == 0.0 ||
          (m.encoder_counts_per_rev >= 256.0 && m.encoder_counts_per_rev <= 1e12)) ||
        !(m.q_noise >= 0.0 && m.q_noise <= 0.01) || !(m.qd_noise >= 0.0 && m.qd_noise <= 1.0) ||
        !(m.gate_sigmas >= 2.0 && m.gate_sigmas <= 20.0) || !finite_nonneg(m.unmodelled_torque) ||
        (m.unmodelled_torque.array() > limits::kMaxExternalTorqueLimit).any() ||
        !(m.prediction_delay_cycles >= 0 && m.prediction_delay_cycles <= 3) ||
        !(m.bias_time >= dt && m.bias_time <= 1.0) ||
        !(m.max_replaced_cycles >= 1 && m.max_replaced_cycles <= 1000) ||
        !(m.force_bias_limit >= 0.0 && m.force_bias_limit <= 100.0) ||
        !(m.estimator_process_scale >= 0.01 && m.estimator_process_scale <= 100.0) ||
        // The estimator's process noise comes from the unmodelled torque: a joint without
        // one would have a filter that never follows the measurements.
        (m.estimator && (m.unmodelled_torque.array() <= 0.0).any()))
      return Status::kInvalidSafetyLimit;
  }
  if (!(c.loop.damping_bound > 0.0 && c.loop.damping_bound <= limits::kMaxLoopDampingBound) ||
      !(c.loop.stiffness_bound > 0.0 && c.loop.stiffness_bound <= limits::kMaxLoopStiffnessBound))
    return Status::kGainOutOfRange;
  for (std::size_t i = 0; i < c.tasks.size(); ++i) {
    const auto& g = c.tasks[i].gains;
    if (!finite_nonneg(g.kp) || !finite_nonneg(g.kd) || !finite_nonneg(g.kf_p) ||
        !finite_nonneg(g.kf_i) || !finite_nonneg(g.kf_d) || !finite_nonneg(g.force_integral_limit))
      return Status::kInvalidGain;
  }
  std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)> targets{};
  for (std::size_t i = 0; i < c.tasks.size(); ++i) targets[i] = c.tasks[i].target;
  if (const Status st = detail::check_targets<Stack>(targets, s.f_max); st != Status::kOk)
    return st;
  if (!c.null_space.q_d.allFinite()) return Status::kInvalidTarget;
  if (!detail::within_joint_limits(params_, c.null_space.q_d)) return Status::kTargetOutOfRange;
  if (const Status st = detail::joint_gains_check(c.null_space.stiffness, c.null_space.damping, dt);
      st != Status::kOk)
    return st;
  if (!c.observer.gain.allFinite() || (c.observer.gain.array() <= 0.0).any())
    return Status::kInvalidGain;
  const double k_dt_max = c.observer.discretization == ObserverDiscretization::kEuler
                              ? limits::kMaxEulerGainTimesDt
                              : limits::kMaxTrapezoidGainTimesDt;
  if ((c.observer.gain.array() * dt > k_dt_max).any()) return Status::kObserverUnstable;
  if (!(c.basis.svd_rcond > 0.0 && c.basis.svd_rcond < 1.0)) return Status::kInvalidGain;
  for (int i = 0; i < Stack::kMainLevels; ++i) {
    const auto cols = c.basis.ott_columns[static_cast<std::size_t>(i)];
    if (cols >= (1u << 7) || std::popcount(cols) != Stack::aug_dim(i))
      return Status::kInvalidPartition;
  }
  if (!(c.dls.threshold > 0.0) || !(c.dls.max_damping > 0.0) || !std::isfinite(c.dls.threshold) ||
      !std::isfinite(c.dls.max_damping))
    return Status::kInvalidGain;
  const auto& f = c.fallback;
  if (!f.tau_ext_limit.allFinite() || (f.tau_ext_limit.array() <= 0.0).any() ||
      !(f.exit_fraction > 0.0 && f.exit_fraction < 1.0) || !finite_nonneg(f.hold_time) ||
      !finite_nonneg(f.blend_in_time) || !finite_nonneg(f.blend_out_time))
    return Status::kInvalidGain;
  if (const Status st = detail::joint_gains_check(f.stiffness, f.damping, dt); st != Status::kOk)
    return st;
  if ((f.tau_ext_limit.array() > limits::kMaxExternalTorqueLimit).any())
    return Status::kInvalidSafetyLimit;
  {  // Collision pipeline (collision.hpp).
    const CollisionConfig& cc = c.collision;
    bool seg_ok = cc.friction_coefficient > 0.0 && cc.friction_coefficient <= 2.0 &&
                  cc.isolation_stations_per_cycle >= 1 &&
                  cc.isolation_stations_per_cycle <= kCylinderStations &&
                  cc.isolation_tie_fraction >= 0.0 && cc.isolation_tie_fraction < 1.0 &&
                  cc.isolation_tie_level >= 0.0 && cc.isolation_tie_level <= 100.0 &&
                  cc.tool_sensor_fraction >= 0.0 && cc.tool_sensor_fraction < 1.0 &&
                  cc.isolation_junction_distance >= 0.0 && cc.isolation_junction_distance <= 0.2 &&
                  cc.isolation_poor_fit > 0.0 && cc.isolation_poor_fit <= 1.0;
    for (const ContactShape& sh : cc.shapes)
      seg_ok = seg_ok && sh.center.allFinite() && sh.center.norm() <= 1.0 &&
               std::abs(sh.axis.norm() - 1.0) < 1e-6 && sh.half_length >= 0.0 &&
               sh.half_length <= 1.0 && sh.radius > 0.0 && sh.radius <= 0.5;
    if (!finite_nonneg(cc.lower) || (cc.lower.array() <= 0.0).any() || !cc.upper.allFinite() ||
        (cc.upper.array() <= cc.lower.array()).any() || !finite_nonneg(cc.impact) ||
        (cc.impact.array() <= 0.0).any() || !finite_nonneg(cc.speed_margin) ||
        !finite_nonneg(cc.isolation_level) ||
        !(cc.release_fraction > 0.0 && cc.release_fraction < 1.0) ||
        !(cc.isolation_fraction >= 0.0 && cc.isolation_fraction < 1.0) ||
        !(cc.detection_gain > 0.0) || !finite_nonneg(cc.reflex_gain) ||
        !(cc.reflex_time >= 0.0 && cc.reflex_time <= 10.0) ||
        !(cc.stop_deceleration > 0.0 && cc.stop_deceleration <= 1e3) || !seg_ok)
      return Status::kInvalidGain;
    if (cc.detection_gain * dt > k_dt_max) return Status::kObserverUnstable;
    if (!(cc.impact_corner > 0.0 && cc.impact_corner < cc.detection_gain) ||
        !(cc.inertia_error >= 0.0 && cc.inertia_error <= 1.0) ||
        !(cc.startup_blanking >= 0.0 && cc.startup_blanking <= 10.0) ||
        !(cc.margin_hold_cycles >= 0 && cc.margin_hold_cycles <= kMaxMarginHold) ||
        !(cc.velocity_window >= 0 && cc.velocity_window <= kMaxVelocityWindow) ||
        !(cc.velocity_window_delay >= 0 && cc.velocity_window_delay <= kMaxVelocityWindowDelay) ||
        !(cc.velocity_window_baseline >= 0 &&
          cc.velocity_window_baseline <= kMaxVelocityWindowBaseline) ||
        !finite_nonneg(cc.velocity_window_torque) || !finite_nonneg(cc.velocity_window_friction) ||
        !(cc.velocity_window_stop_speed >= 0.0 && cc.velocity_window_stop_speed <= 10.0) ||
        (cc.velocity_window_friction.array() > limits::kMaxExternalTorqueLimit).any() ||
        !(cc.velocity_window_margin >= 0.0 && cc.velocity_window_margin <= 10.0) ||
        (cc.velocity_window_torque.array() > limits::kMaxExternalTorqueLimit).any() ||
        // The test needs the sensing check's model acceleration (sensing_predict()).
        (cc.velocity_window > 0 && !c.sensing.plausibility && !c.sensing.estimator))
      return Status::kInvalidGain;
    // The noise margin of the levels (collision.hpp, detection_noise()).
    if (!finite_nonneg(cc.residual_noise) || !finite_nonneg(cc.impact_noise) ||
        (cc.residual_noise.array() > limits::kMaxExternalTorqueLimit).any() ||
        (cc.impact_noise.array() > limits::kMaxExternalTorqueLimit).any() ||
        !(cc.noise_sigmas >= 0.0 && cc.noise_sigmas <= 20.0) ||
        !(cc.false_alarms_per_hour > 0.0 && cc.false_alarms_per_hour <= 3.6e6) ||
        !finite_nonneg(cc.noise_row_bound) || (cc.noise_row_bound.array() > 1e3).any() ||
        !(cc.isolation_noise_sigmas >= 0.0 && cc.isolation_noise_sigmas <= 20.0))
      return Status::kInvalidGain;
    if (const Status st = detail::joint_gains_check(cc.hold_stiffness, cc.hold_damping, dt);
        st != Status::kOk)
      return st;
  }
  // Ranges last: a gain that is finite and non-negative but beyond its bound.
  for (std::size_t i = 0; i < c.tasks.size(); ++i)
    if (!detail::task_gains_in_range(Stack::kTables.tasks[i].kind, c.tasks[i].gains, dt, s.f_max))
      return Status::kGainOutOfRange;
  // Accepted: from here on the controller is reconfigured, and not started.
  configured_ = false;
  started_ = false;
  // The estimator's steady-state gains (sensing.hpp) at the inertia of q_d, the
  // configuration the arm works about.
  estimator_gains_ = EstimatorGains{};
  if (c.sensing.estimator) {
    model::update_dynamics(params_, mws_, c.null_space.q_d, Vec7::Zero());
    Cholesky<7> M_factor;
    M_factor.compute(mws_.M);
    estimator_gains_ = estimator_gains(c.sensing, M_factor, dt);
  }
  config_ = c;
  det_observer_config_ = c.observer;
  noise_at_pose_ = (c.collision.noise_row_bound.array() > 0.0).any();
  det_observer_config_.gain.setConstant(c.collision.detection_gain);
  window_noise_.setZero();
  window_sigmas_ = 0.0;
  window_friction_ = (c.collision.velocity_window_friction.array() > 0.0).any();
  if (c.collision.velocity_window > 0) {
    window_noise_ = velocity_window_noise(
        c.observer.gain, c.observer.discretization == ObserverDiscretization::kEuler,
        c.collision.velocity_window, c.collision.velocity_window_baseline,
        c.collision.velocity_window_delay, c.sensing.qd_noise, dt);
    window_sigmas_ = sigma_multiple(c.collision.false_alarms_per_hour, dt, kVelocityWindowSignals);
  }
  configured_ = true;
  prev_saturated_ = 0;
  out_ = Output<Stack>{};
  out_.status.set(Flag::kNotStarted);
  return Status::kOk;
}

template <class Stack>
Status Controller<Stack>::set_targets(
    const std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)>& targets) noexcept {
  if (!configured_) return Status::kNotConfigured;
  if (const Status st = detail::check_targets<Stack>(targets, config_.safety.f_max);
      st != Status::kOk)
    return st;
  for (std::size_t i = 0; i < targets.size(); ++i) config_.tasks[i].target = targets[i];
  return Status::kOk;
}

template <class Stack>
Status Controller<Stack>::set_null_space_target(const Vec7& q_d) noexcept {
  if (!configured_) return Status::kNotConfigured;
  if (!q_d.allFinite()) return Status::kInvalidTarget;
  if (!detail::within_joint_limits(params_, q_d)) return Status::kTargetOutOfRange;
  config_.null_space.q_d = q_d;
  return Status::kOk;
}

template <class Stack>
void Controller<Stack>::fill_jacobians() noexcept {
  // Tool tip = origin of the model's tool frame; wrist = origin of DH frame 5 (one generated
  // program for the four matrices).
  model::task_point_jacobians(mws_, J_tip_, Jdot_tip_, J_wrist_, Jdot_wrist_);
  proj_.M = mws_.M;
  proj_.M_dot = mws_.C + mws_.C.transpose();  // dM/dt = C + C^T (Christoffel C)
  for_each_level<Stack>([&](auto level) {
    constexpr int i = decltype(level)::value;
    auto& L = proj_.template level<i>();
    constexpr int first = Stack::kFirstRow[static_cast<std::size_t>(i)];
    for (int k = 0; k < Stack::kDims[static_cast<std::size_t>(i)]; ++k) {
      const RowSpec& row = Stack::kTables.rows[static_cast<std::size_t>(first + k)];
      const bool tip = row.point == TaskPoint::kToolTip;
      L.J.row(k) = (tip ? J_tip_ : J_wrist_).row(row.component);
      L.Jdot.row(k) = (tip ? Jdot_tip_ : Jdot_wrist_).row(row.component);
    }
  });
}

template <class Stack>
Status Controller<Stack>::start(const Vec7& q0, const Vec7& qd0, const Vec3& f0) noexcept {
  started_ = false;
  if (!configured_) return Status::kNotConfigured;
  if (check_input(params_, config_.safety, q0, qd0, f0, config_.nominal_dt) != 0u)
    return Status::kInvalidInput;
  // Force sensor bias (SensorModel::tare_force_at_start): the tool must be free now.
  if (config_.sensing.tare_force_at_start && f0.norm() > config_.sensing.force_bias_limit)
    return Status::kInvalidInput;
  force_bias_ = config_.sensing.tare_force_at_start ? f0 : Vec3(Vec3::Zero());
  model::update_dynamics(params_, mws_, q0, qd0);
  fill_jacobians();
  proj_.qd = qd0;
  project<Stack>(config_.basis, config_.dls, proj_);
  bool singular = false;
  for_each_level<Stack>([&](auto level) {
    singular = singular || proj_.template level<decltype(level)::value>().damped;
  });
  if (singular) return Status::kSingularStart;
  // The loops' gains need no check at q0: they are shaped in every cycle for the
  // configuration at hand (config.hpp, limits).

  observer_start(observer_, mws_.M, qd0);  // p(0) = M(q0) qd0, r(0) = 0
  observer_start(det_observer_, mws_.M, qd0);
  r_det_low_.setZero();
  inertia_torque_.setZero();
  margin_hold_ = MarginHold{};
  velocity_window_reset(velocity_window_);
  since_start_ = 0.0;
  collision_base_.setZero();
  isolation_ = IsolationSweep{};
  tool_det_.setZero();
  tool_low_.setZero();
  tool_base_.setZero();
  contact_class_ = ContactClass::kNone;
  collision_latched_ = false;
  holding_ = false;
  since_detection_ = 0.0;
  reaction_time_ = 0.0;
  have_tau_prev_ = false;
  resync_observer_ = false;
  fallback_reset(fallback_);
  force_integral_.fill(0.0);
  q_last_valid_ = q0;
  g_last_valid_ = mws_.g;
  q_prev_ = q0;
  q_prev_ok_ = true;
  sensing_reset(sensing_);
  sensing_set_inertia(config_.sensing, sensing_, proj_.M_factor);
  sensing_.q_used = q0;  // the first cycle is checked against the start state
  sensing_.qd_used = qd0;
  sensing_.valid = true;
  sensing_.q_estimate = q0;
  sensing_.qd_estimate = qd0;
  sensing_.estimate_valid = true;
  stale_cycles_ = 0;
  fault_latched_ = false;  // start() is an explicit reset too
  prev_saturated_ = 0;
  out_ = Output<Stack>{};
  out_.mode = Mode::kTasks;
  started_ = true;
  return Status::kOk;
}

template <class Stack>
void Controller<Stack>::safe_hold(std::uint32_t reason, const Input& in, bool qd_trusted,
                                  std::uint8_t brake_joints, bool reset_sensing) noexcept {
  // Defined safe output that stops the arm from any state (docs/controller.md, "Safe
  // hold"): the gravity torque of the best available configuration plus a brake on the
  // best available velocity, limited only by the torque limits.
  //  - Configuration: the measured q if it is plausible: finite and inside the guard, or
  //    reached from the previous position at a physical speed (an arm that really left the
  //    position range is braked and held where it is); otherwise the last valid q.
  //  - Velocity: the measured qd if the caller trusts it and it is finite and inside the
  //    guard or agrees with the position difference (a fast arm is real when its positions
  //    move as fast); otherwise the difference of the last two plausible positions;
  //    otherwise none (braking on a rejected qd, e.g. 1e308, would push the arm).
  //  - Brake: M v / brake_time (M at that configuration), never clipped to qd_max; scaled
  //    as a whole or clipped per joint to the torque limits, whichever dissipates more, so
  //    the arm decelerates at what the drives can do (dt / brake_time <= kLoopDampingBound,
  //    checked by configure()).
  // Observer, integrators and fallback state are frozen.
  out_.status.bits |= reason;
  const SafetyConfig& s = config_.safety;
  const bool dt_ok = std::isfinite(in.dt) && in.dt > 0.0 && in.dt <= s.dt_max;
  const bool q_finite = in.q.allFinite();
  // At most 0.5 rad per cycle (500 rad/s at 1 kHz, beyond any arm's mechanics, far below
  // what a corrupted reading jumps): the position of an arm that moved there.
  const bool q_continuous = q_finite && q_prev_ok_ && (in.q - q_prev_).cwiseAbs().maxCoeff() <= 0.5;
  const bool q_plausible = q_finite && (position_in_guard(params_, s, in.q) || q_continuous);
  const bool have_difference = q_continuous && dt_ok;
  Vec7 difference = Vec7::Zero();
  if (have_difference) difference = (in.q - q_prev_) / in.dt;
  bool qd_usable = qd_trusted && in.qd.allFinite();
  if (qd_usable && !velocity_in_guard(params_, s, in.qd)) {
    const double gate = position_gate(config_.sensing) / (dt_ok ? in.dt : config_.nominal_dt);
    qd_usable = have_difference &&
                ((in.qd - difference).array().abs() <= 0.25 * in.qd.array().abs() + gate).all();
  }
  Vec7 brake_velocity = Vec7::Zero();
  if (qd_usable) {
    brake_velocity = in.qd;
  } else if (have_difference) {
    brake_velocity = difference;
  }
  for (int j = 0; j < 7; ++j)
    if (((brake_joints >> j) & 1u) == 0) brake_velocity(j) = 0.0;
  // Gravity and inertia at the best configuration: the measured one if plausible (the arm
  // may be far from the last valid pose, and a brake built on another pose's M can be a
  // stiff, unstable damper for the modes whose inertia changed most), else the last valid.
  Vec7 tau = g_last_valid_;
  const Mat7* M = &proj_.M;
  if (q_plausible) {
    model::update_dynamics(params_, mws_, in.q, Vec7::Zero());
    tau = mws_.g;
    M = &mws_.M;
  }
  // The brake M v / brake_time: a damping matrix proportional to the inertia, so every mode
  // decelerates alike (qdd = -v / brake_time on the model, a loop gain dt / brake_time
  // whatever the mode's inertia) and the power -v^T M v / brake_time is negative for any SPD
  // M. A joint without fresh data gets no brake torque (its row is zero; its velocity,
  // unknown, counts as zero), so the power is that of the fresh joints' block of M. Of two
  // ways to meet the torque limits the one that dissipates more power v^T brake is taken:
  // the brake scaled as a whole (direction kept, always dissipative), or clipped per joint
  // (each joint's full torque; taken only when it dissipates more, so never negative).
  Vec7 brake = *M * brake_velocity / s.brake_time;
  double share = 1.0;
  Vec7 clipped = brake;
  for (int j = 0; j < 7; ++j) {
    if (((brake_joints >> j) & 1u) == 0) brake(j) = 0.0;
    const double lim = s.torque_scale * params_.tau_max(j);
    const double room = brake(j) > 0.0 ? tau(j) + lim : lim - tau(j);
    if (std::abs(brake(j)) > 0.0 && room >= 0.0) share = std::min(share, room / std::abs(brake(j)));
    clipped(j) = std::clamp(brake(j), tau(j) - lim, tau(j) + lim);
  }
  if (brake_velocity.dot(clipped) > share * brake_velocity.dot(brake)) {
    tau -= clipped;
  } else {
    tau -= share * brake;
  }
  out_.tau_command = tau;
  out_.status.saturated_joints =
      saturate_torque(params_.tau_max, config_.safety.torque_scale, tau, out_.tau);
  if (out_.status.saturated_joints != 0) out_.status.set(Flag::kTorqueSaturated);
  out_.mode = Mode::kSafeHold;
  // The arm moved under a torque the observer did not integrate: re-anchor it at the
  // next valid cycle so r continues instead of jumping.
  resync_observer_ = true;
  if (reset_sensing) sensing_reset(sensing_);
  remember_position(in.q, q_plausible && brake_joints == 0x7F);
  tau_prev_ = out_.tau;
}

template <class Stack>
void Controller<Stack>::clear_collision() noexcept {
  collision_latched_ = false;
  holding_ = false;
  reaction_time_ = 0.0;
}

template <class Stack>
void Controller<Stack>::update_collision(const Input& in, const Vec7& p, const Vec7& tau_int,
                                         const Vec7& b, const Vec3& f_f, bool anchor) noexcept {
  const CollisionConfig& cc = config_.collision;
  const ObserverConfig& dc = det_observer_config_;  // K_det on every joint (configure())
  if (anchor) {
    // No interval to integrate: the first cycle after start() (no torque held before it)
    // or after a hold; r_det continues from its last value, no jump.
    observer_reanchor(dc, det_observer_, p);
  } else {
    observer_update(dc, det_observer_, p, tau_int, b, in.dt);  // eq. 21 with K_det
  }
  const Vec7& r = det_observer_.r;
  // Low pass at w_c (backward Euler, stable at any dt) and the high pass r_hp.
  const double a = cc.impact_corner * in.dt / (1.0 + cc.impact_corner * in.dt);
  const Vec7 low_before = r_det_low_;  // the onset's baseline: before this cycle's rise
  r_det_low_ += a * (r - r_det_low_);
  const Vec7 r_hp = r - r_det_low_;
  // The tool sensor's accidental force on the robot (f_tip is the robot's force on the
  // environment; its intentional part, eq. 1, is outside r as well), through the same
  // first-order filter as r_det (K_det, backward Euler) and the same low pass.
  {
    const Vec3 f_acc = f_f - in.f_tip;
    const double kd = cc.detection_gain * in.dt / (1.0 + cc.detection_gain * in.dt);
    if (anchor) {
      tool_det_ = f_acc;
    } else {
      tool_det_ += kd * (f_acc - tool_det_);
    }
  }
  const Vec3 tool_low_before = tool_low_;
  tool_low_ += a * (tool_det_ - tool_low_);
  const ContactClass previous = contact_class_;
  // The noise terms: configured, or at this pose (CollisionConfig::noise_row_bound); one
  // call site of the classification either way (the free cycle's cost, issue 23).
  const Vec7* residual_noise = &cc.residual_noise;
  const Vec7* impact_noise = &cc.impact_noise;
  Vec7 pose_residual_noise, pose_impact_noise;
  if (noise_at_pose_) {
    const Vec7 s = noise_pose_scale(cc, mws_.M);
    pose_residual_noise = s.cwiseProduct(cc.residual_noise);
    pose_impact_noise = s.cwiseProduct(cc.impact_noise);
    residual_noise = &pose_residual_noise;
    impact_noise = &pose_impact_noise;
  }
  const Vec7 margin = held_margin(cc, margin_hold_, level_margin(cc, in.qd, inertia_torque_));
  Classification k =
      classify_on_margin(cc, r, r_hp, margin, previous, *residual_noise, *impact_noise);
  if (cc.velocity_window > 0) {
    // The velocity-window test (collision.hpp): sensing_.accel is still the prediction made
    // in the last cycle (sensing_predict() runs after this), a_(k-1); the checked qd.
    // Nor while the section 5.4 fallback blends or holds: its model term is that of the
    // task law's motion (docs/collisions.md: after a platform strike the impedance's
    // settling fired it 74 times on seed 2); it refills after the blend ends.
    if (anchor || !sensing_.have_accel || fallback_.blend > 0.0)
      velocity_window_reset(velocity_window_);
    // The friction term of the joints that stopped or were stuck in the window's span
    // (none configured, the tuned term: no counters).
    const Vec7 friction =
        window_friction_
            ? velocity_window_stops(
                  velocity_window_, sensing_.qd_used, cc.velocity_window_stop_speed,
                  cc.velocity_window_friction,
                  static_cast<double>(cc.velocity_window + cc.velocity_window_baseline + 1))
            : Vec7(Vec7::Zero());
    Vec7 W;
    // Not before twice the blanking: the slow observer's r still converges to the static
    // model error then (time constant 1/K = 20 ms), an exponential the baseline does not
    // remove (docs/collisions.md, "The velocity-window test": on tuning seed 1 with +-10 %
    // masses two impact runs alarmed before their contact without this, one with it).
    if (sensing_.have_accel &&
        velocity_window_update(cc.velocity_window, cc.velocity_window_baseline,
                               cc.velocity_window_delay, velocity_window_, sensing_.qd_used,
                               Vec7(sensing_.accel * in.dt), W) &&
        since_start_ > 2.0 * cc.startup_blanking) {
      const Vec7 level = velocity_window_level(
          cc, window_sigmas_, window_noise_, sensing_.inverse_inertia_abs, margin, friction, in.dt);
      if ((W.cwiseAbs().array() > level.array()).any()) {
        k.impact = true;
        k.contact_class = ContactClass::kCollision;
      }
    }
  }
  since_start_ += in.dt;
  if (since_start_ <= cc.startup_blanking) {
    k.contact_class = ContactClass::kNone;
    k.impact = false;
  }
  contact_class_ = k.contact_class;
  // This cycle's commanded acceleration, for the next cycle's margin.
  // (proj_.M_factor: this cycle's factor of M, from the projections.)
  const Vec7 qdd_cmd = proj_.M_factor.solve(Vec7(out_.tau - mws_.g - coriolis_));
  // |M| |qdd_cmd| by columns: the lazy product of the two abs expressions is evaluated
  // coefficient by coefficient, unvectorized (200 instructions; the same sums, round-off).
  inertia_torque_ = mws_.M.col(0).cwiseAbs() * std::abs(qdd_cmd(0));
  for (int j = 1; j < 7; ++j) inertia_torque_ += mws_.M.col(j).cwiseAbs() * std::abs(qdd_cmd(j));
  if (previous == ContactClass::kNone && contact_class_ != ContactClass::kNone) {
    // Onset: an impact's collision torque is r_det minus its low pass (the static model
    // error and a push in progress), a contact's the whole r_det.
    collision_base_ = k.impact ? low_before : Vec7(Vec7::Zero());
    tool_base_ = k.impact ? tool_low_before : Vec3(Vec3::Zero());
  }
  if (contact_class_ == ContactClass::kNone) {
    since_detection_ = 0.0;
    collision_base_.setZero();
    // The event ended: the next one starts a new sweep (between events the sweep is not
    // touched, so this runs once per event, not every free cycle).
    if (previous != ContactClass::kNone) isolation_ = IsolationSweep{};
  } else if (previous != ContactClass::kNone) {
    since_detection_ += in.dt;
  }
  CollisionReport& rep = out_.collision;
  // Every field is written below; those of a fit only during an event (contact_class_ not
  // kNone), and they are cleared in the first cycle after it: a free cycle writes none.
  rep.reacting = false;
  if (previous != ContactClass::kNone) {
    rep.link = 0;
    rep.ambiguous_link = 0;
    rep.fitted = false;
    rep.fit_age = 0.0;
    rep.fit_residual = 0.0;
    rep.force.setZero();
    rep.point.setZero();
    rep.torque.setZero();
  }
  rep.contact_class = contact_class_;
  rep.impact = k.impact;
  rep.residual = r;
  rep.impact_residual = r_hp;
  rep.lower_level = k.lower_level;
  rep.upper_level = k.upper_level;
  rep.impact_level = k.impact_level;
  rep.time_since_detection = since_detection_;
  if (contact_class_ != ContactClass::kNone) {
    const Vec7 e = r - collision_base_;
    rep.torque = e;
    isolation_sweep_step(cc, mws_, isolation_, e, ToolForce{true, Vec3(tool_det_ - tool_base_)});
    if (isolation_.done) {
      rep.fitted = true;
      rep.link = isolation_.link;
      rep.ambiguous_link = isolation_.ambiguous_link;
      rep.force = isolation_.best.force;
      rep.point = isolation_.best.point;
      rep.fit_residual = isolation_.best.residual;
      rep.fit_age = static_cast<double>(isolation_.result_age) * in.dt;
    } else {
      rep.link = isolate_link(e, isolation_levels(cc), cc.isolation_fraction);
    }
    out_.status.set(contact_class_ == ContactClass::kCollision ? Flag::kCollision : Flag::kContact);
  }
  if (contact_class_ == ContactClass::kCollision && cc.reaction != CollisionReaction::kContinue &&
      !collision_latched_) {
    collision_latched_ = true;
    holding_ = false;
    reaction_time_ = 0.0;
  }
  rep.reacting = collision_latched_;
  if (collision_latched_) out_.status.set(Flag::kCollision);
}

// The latched reaction (collision.hpp), computed with the previous cycle's collision torque
// e = r_det - base: reflex = gravity + K_R e - D qd (De Luca 2006's reflex torque: the arm
// gives way in the direction it was struck) for reflex_time; stop = gravity + C qd + M a
// with a = -qd / (10 dt) bounded by stop_deceleration (loop gain 0.1, inside the region
// of config.hpp limits) until every |qd| < 0.01 rad/s; then a joint impedance at the
// configuration reached. Damping and stiffness shaped per joint like the fallback's
// (Output::joint_gain_scale reports the factor).
template <class Stack>
void Controller<Stack>::collision_reaction_torque(const Input& in, const Vec7& tau_contact,
                                                  Vec7& tau) noexcept {
  const CollisionConfig& cc = config_.collision;
  const Vec7 gc = mws_.g + tau_contact;
  if (!holding_) {
    if (cc.reaction == CollisionReaction::kReflex) {
      if (reaction_time_ < cc.reflex_time) {
        const Vec7 scale = joint_loop_scale(cc.hold_damping, Vec7::Zero(), in.dt);
        out_.joint_gain_scale = scale;
        tau = gc + cc.reflex_gain.cwiseProduct(det_observer_.r - collision_base_) -
              scale.cwiseProduct(cc.hold_damping).cwiseProduct(in.qd);
      } else {
        holding_ = true;
        hold_anchor_ = in.q;
      }
    } else {  // kStop
      if (in.qd.cwiseAbs().maxCoeff() < 0.01) {
        holding_ = true;
        hold_anchor_ = in.q;
      } else {
        const double a_max = cc.stop_deceleration;
        const Vec7 a = (-in.qd / (10.0 * in.dt)).cwiseMax(-a_max).cwiseMin(a_max);
        tau = gc;
        tau += coriolis_;
        tau.noalias() += mws_.M * a;
      }
    }
  }
  if (holding_) {
    const Vec7 scale = joint_loop_scale(cc.hold_damping, cc.hold_stiffness, in.dt);
    out_.joint_gain_scale = scale;
    tau = gc + scale.cwiseProduct(cc.hold_stiffness.cwiseProduct(hold_anchor_ - in.q) -
                                  cc.hold_damping.cwiseProduct(in.qd));
  }
  reaction_time_ += in.dt;
}

template <class Stack>
void Controller<Stack>::clear_fault() noexcept {
  if (!fault_latched_) return;
  fault_latched_ = false;
  stale_cycles_ = 0;
  q_prev_ok_ = false;  // no position difference across the fault
  sensing_reset(sensing_);
  resync_observer_ = true;
}

// Stale data (config.hpp, SafetyConfig::stale_*): hold the previous torque for at most
// stale_hold_cycles, then the safe hold with the brake on the joints with fresh data,
// then the latched fault. The observer is frozen throughout and re-anchored afterwards;
// the position difference is not used across stale cycles.
template <class Stack>
bool Controller<Stack>::handle_stale(const Input& in) noexcept {
  const std::uint8_t fresh = in.joints_fresh & 0x7F;
  const bool stale = fresh != 0x7F || !in.force_fresh;
  if (!stale && !fault_latched_) {
    stale_cycles_ = 0;
    return false;
  }
  const SafetyConfig& s = config_.safety;
  if (stale) {
    out_.status.set(Flag::kStaleData);
    out_.status.stale_joints = static_cast<std::uint8_t>(~fresh & 0x7F);
    if (stale_cycles_ < 1000000) ++stale_cycles_;
    if (stale_cycles_ > s.stale_fault_cycles) fault_latched_ = true;
  }
  if (fault_latched_) {
    safe_hold(static_cast<std::uint32_t>(Flag::kFaultLatched), in, !stale, fresh);
    out_.mode = Mode::kFault;
    return true;
  }
  if (stale_cycles_ <= s.stale_hold_cycles && have_tau_prev_) {
    out_.tau = tau_prev_;
    out_.tau_command = tau_prev_;
    out_.mode = Mode::kHoldTorque;
    resync_observer_ = true;
    q_prev_ok_ = false;
    sensing_reset(sensing_);  // the next fresh sample is several cycles after the last one
    return true;
  }
  safe_hold(static_cast<std::uint32_t>(Flag::kStaleData), in, true, fresh);
  q_prev_ok_ = false;
  return true;
}

template <class Stack>
void Controller<Stack>::remember_position(const Vec7& q, bool in_guard) noexcept {
  if (in_guard) q_prev_ = q;
  q_prev_ok_ = in_guard;
}

// Per joint j: s_j = 1 / max(1, w_j (dt d_j / kLoopDampingBound + dt^2 k_j /
// kLoopStiffnessBound)) with w_j = sum_i |(M^-1)_ji| of the last valid cycle's M (the
// factor in proj_, which the safe hold leaves untouched). Then every row of diag(s g)
// M^-1 sums to at most 1 in absolute value, so (Gershgorin, and diag(g) M^-1 is similar
// to M^-1 diag(g)) no mode of the joint-space loop leaves the region of config.hpp.
// Computed only where a joint-space loop acts (fallback, safe hold), not every cycle.
template <class Stack>
Vec7 Controller<Stack>::joint_loop_scale(const Vec7& damping, const Vec7& stiffness,
                                         double dt) const noexcept {
  if (!config_.loop.shaping) return Vec7::Ones();
  const Vec7 w = proj_.M_factor.inverse().cwiseAbs().rowwise().sum();
  const Vec7 g = (dt / config_.loop.damping_bound) * damping +
                 (dt * dt / config_.loop.stiffness_bound) * stiffness;
  return (w.cwiseProduct(g).array().max(1.0)).inverse().matrix();
}

// eq. 24 (position) and eq. 25 (orientation): the commanded acceleration of the task's
// rows, damping the MEASURED task velocity xd_bar = Jbar_i qd (config.hpp, TaskGains).
// `first` is the task's first row in its level; e its error (task_error()).
template <int N>
void motion_task_command(const TaskSpec& spec, const TaskConfig& tc, const Vec3& e,
                         const Mat<N, 1>& xd_bar, int first, Mat<N, 1>& acc) noexcept {
  int k = first;
  for (int c = 0; c < 3; ++c) {
    if (((spec.axes >> c) & 1u) == 0) continue;
    if (spec.kind == TaskKind::kPosition) {
      acc(k) = tc.target.xdd_d(c) + tc.gains.kp(c) * e(c) +
               tc.gains.kd(c) * (tc.target.xd_d(c) - xd_bar(k));
    } else {
      acc(k) = tc.gains.kp(c) * e(c) - tc.gains.kd(c) * xd_bar(k);
    }
    ++k;
  }
}

// eq. 23: PI on f~ = e(0) with anti-windup (the integral advances only when `integrate`
// and is clamped to +-force_integral_limit), damping on the measured xd_f. Returns true
// if the clamp acted.
[[nodiscard]] inline bool force_task_command(const TaskConfig& tc, double f_error, double xd_f,
                                             bool integrate, double dt, double& integral,
                                             double& acc) noexcept {
  if (integrate) integral += f_error * dt;
  const double lim = tc.gains.force_integral_limit;
  bool clamped = false;
  if (integral > lim || integral < -lim) {
    integral = integral > lim ? lim : -lim;
    clamped = true;
  }
  acc = tc.gains.kf_p * f_error + tc.gains.kf_i * integral - tc.gains.kf_d * xd_f;
  return clamped;
}

template <class Stack>
void Controller<Stack>::compute_task_torque(const Input& in, const Vec7& tau_contact,
                                            Vec7& tau) noexcept {
  const bool comp = config_.observer.compensation;
  // M^-1 r_{k-1} (Algorithm 1), once for the compensation of every level (task_law.hpp).
  const Vec7 minv_r = comp ? proj_.M_factor.solve(observer_.r) : Vec7(Vec7::Zero());
  // Anti-windup of eq. 23: the force integrals stand still while the fallback blends in
  // and while the previous cycle's torque was clipped (that torque did not act in full).
  const bool integrate = fallback_.blend <= 0.0 && prev_saturated_ == 0;
  tau.setZero();
  const TaskState state{mws_.frame[model::index(model::Frame::kTool)].p,
                        mws_.frame[model::index(model::Frame::kWrist)].p,
                        mws_.frame[model::index(model::Frame::kTool)].R, in.f_tip};
  bool first_force = true;
  bool clamped = false;

  for_each_level<Stack>([&](auto level) {
    constexpr int i = decltype(level)::value;
    auto& L = proj_.template level<i>();
    constexpr int N = std::remove_reference_t<decltype(L)>::kDim;
    const Mat<N, 1>& xd_bar = L.velocity;  // measured task velocity Jbar_i qd, decoupled coords
    Mat<N, 1> acc;
    for (std::size_t t = 0; t < Stack::kTables.tasks.size(); ++t) {
      const TaskSpec& spec = Stack::kTables.tasks[t];
      if (spec.level != i) continue;
      const TaskConfig& tc = config_.tasks[t];
      const Vec3 e = task_error(spec, tc.target, state);
      out_.task_error[t] = e;
      int k = spec.first_row;
      for (int c = 0; c < 3; ++c)
        if ((spec.axes >> c) & 1u)
          out_.task_velocity[t](spec.kind == TaskKind::kForce ? 0 : c) = xd_bar(k++);
      if (spec.kind == TaskKind::kForce) {
        clamped = force_task_command(tc, e(0), xd_bar(spec.first_row), integrate, in.dt,
                                     force_integral_[t], acc(spec.first_row)) ||
                  clamped;
        if (first_force) {
          out_.force_error = e(0);
          out_.force_integral = force_integral_[t];
          first_force = false;
        }
      } else {
        motion_task_command<N>(spec, tc, e, xd_bar, spec.first_row, acc);
      }
    }
    if (comp) acc += observer_compensation(L, minv_r);
    add_level_torque(L, acc, tau);
    out_.singularity_measure[static_cast<std::size_t>(i)] = L.singularity;
    out_.basis[static_cast<std::size_t>(i)] = L.basis;
    if (L.damped) out_.status.set(Flag::kSingular);
    if (L.basis == BasisMethod::kSvd) out_.status.set(Flag::kBasisSvd);
  });
  if (clamped) out_.status.set(Flag::kForceIntegralClamped);

  // Level r: eq. 26 in eq. 19 (task_law.hpp).
  const Vec7 q_err = config_.null_space.q_d - in.q;
  out_.null_space_error = q_err;
  Mat<Stack::kNullDim, Stack::kNullDim> S;
  out_.null_space_gain_scale =
      null_space_gain_shaping(proj_.null, config_.null_space, config_.loop, in.dt, S);
  add_null_space_torque(proj_, mws_.C, Vec7(coriolis_ + coriolis_transposed_), q_err,
                        config_.null_space, S, tau);

  // eq. 19: + J_f^T f_f + C qd + g
  tau += tau_contact;
  tau += coriolis_;
  tau += mws_.g;
}

template <class Stack>
void Controller<Stack>::compute_impedance_torque(const Input& in, const Vec7& tau_contact,
                                                 Vec7& tau) noexcept {
  const Vec7 gc = mws_.g + tau_contact;
  out_.joint_gain_scale =
      joint_loop_scale(config_.fallback.damping, config_.fallback.stiffness, in.dt);
  tau = joint_impedance_torque(config_.fallback, out_.joint_gain_scale, fallback_.q_anchor, in.q,
                               in.qd, gc);
}

template <class Stack>
const Output<Stack>& Controller<Stack>::step(const Input& in) noexcept {
  cycle(in);
  prev_saturated_ = out_.status.saturated_joints;
  return out_;
}

// A finite joint reading beyond the guard (with dt and the force in range) may be a single
// glitch: the plausibility check decides first, and the guard judges the values it keeps.
// Up to twice the guard's reach only: beyond, a reading is a sensor fault whatever it is.
template <class Stack>
bool Controller<Stack>::glitch_may_explain(std::uint32_t bad, const Input& in) const noexcept {
  if (bad != static_cast<std::uint32_t>(Flag::kInputOutOfRange) || !config_.sensing.plausibility ||
      !sensing_.valid || fault_latched_)
    return false;
  SafetyConfig wide = config_.safety;
  wide.q_invalid_margin *= 2.0;
  wide.qd_invalid_factor *= 2.0;
  return in.dt > 0.0 && in.dt <= config_.safety.dt_max && in.f_tip.norm() <= config_.safety.f_max &&
         position_in_guard(params_, wide, in.q) && velocity_in_guard(params_, wide, in.qd);
}

template <class Stack>
void Controller<Stack>::cycle(const Input& in) noexcept {
  out_.status = StatusFlags{};
  if (!started_) {
    out_.status.set(Flag::kNotStarted);
    out_.tau.setZero();
    out_.tau_command.setZero();
    out_.mode = Mode::kNotStarted;
    return;
  }
  if (!config_.observer.compensation) out_.status.set(Flag::kObserverCompensationOff);
  const std::uint32_t bad = check_input(params_, config_.safety, in.q, in.qd, in.f_tip, in.dt);
  const bool deferred = bad != 0u && glitch_may_explain(bad, in);
  if (bad != 0u && !deferred) {
    safe_hold(bad, in, true);
    if (fault_latched_) out_.mode = Mode::kFault;
    return;
  }
  if (handle_stale(in)) return;
  // From here on the cycle works on `x`: the input with every implausible channel replaced
  // by the one-cycle prediction (sensing.hpp), so a single-sample glitch of q or qd reaches
  // neither the torque nor the observer; and the tip force less its tared bias.
  Input x = in;
  x.f_tip -= force_bias_;
  const SensingResult sense = sensing_check(config_.sensing, sensing_, in.q, in.qd, in.dt);
  x.q = sensing_.q_used;
  x.qd = sensing_.qd_used;
  if (config_.sensing.estimator) {
    // The filtered state (sensing.hpp, estimator): a replaced channel is left out of it.
    estimator_update(estimator_gains_, sensing_, in.q, in.qd, sense, in.dt);
    if (config_.sensing.estimator_position) x.q = sensing_.q_estimate;
    x.qd = sensing_.qd_estimate;
  }
  out_.status.q_glitch_joints = sense.q_replaced;
  out_.status.qd_glitch_joints = sense.qd_replaced;
  if (sense.qd_replaced != 0) out_.status.set(Flag::kVelocityGlitch);
  if (sense.q_replaced != 0) out_.status.set(Flag::kPositionGlitch);
  if (deferred && !(position_in_guard(params_, config_.safety, x.q) &&
                    velocity_in_guard(params_, config_.safety, x.qd))) {
    safe_hold(bad, in, true);  // the reading was plausible: a real motion beyond the guard
    return;
  }
  // Monitoring reports the values the cycle uses (a replaced glitch is reported as one).
  monitor_joints(params_, config_.safety, x.q, x.qd, out_.status);
  if (sense.broken != 0) {
    // A channel that stays implausible is a broken sensor. The sensing state is kept, so
    // the hold lasts while the channel disagrees; the brake uses the plausible values.
    safe_hold(static_cast<std::uint32_t>(Flag::kVelocityInconsistent), x, true, 0x7F, false);
    return;
  }
  remember_position(x.q, true);
  process(x);
}

template <class Stack>
void Controller<Stack>::process(const Input& in) noexcept {
  model::update_dynamics(params_, mws_, in.q, in.qd);
  coriolis_.noalias() = mws_.C * in.qd;  // C qd, for eq. 19, the prediction and the margin
  coriolis_transposed_.noalias() = mws_.C.transpose() * in.qd;  // C^T qd, for eq. 21 and eq. 26
  fill_jacobians();
  proj_.qd = in.qd;
  project<Stack>(config_.basis, config_.dls, proj_, ChainOutputs::kCycle);
  out_.joint_gain_scale.setOnes();  // set by the joint impedance when it acts

  // Fallback decision on the estimate of the previous cycle, -r_{k-1}.
  const Vec7 tau_ext_prev = -observer_.r;
  if (fallback_update(config_.fallback, fallback_, tau_ext_prev, in.q, in.dt))
    out_.status.set(Flag::kExternalTorqueHigh);

  // J_f^T f_f (eq. 1): fed forward in eq. 19 and excluded from the observer (eq. 21).
  const Vec3 f_f = intentional_contact_force(config_.contact_force, Stack::kForceAxes, in.f_tip);
  const Vec7 tau_contact = J_tip_.template topRows<3>().transpose() * f_f;

  Vec7 tau = Vec7::Zero();
  Vec7 tau_tasks = Vec7::Zero();
  compute_task_torque(in, tau_contact, tau_tasks);
  const double beta = fallback_.blend;
  if (beta > 0.0) {
    Vec7 tau_imp;
    compute_impedance_torque(in, tau_contact, tau_imp);
    tau = (1.0 - beta) * tau_tasks + beta * tau_imp;
    out_.status.set(Flag::kFallback);
    out_.mode =
        beta >= 1.0 ? Mode::kImpedance : (fallback_.engaged ? Mode::kToImpedance : Mode::kToTasks);
  } else {
    tau = tau_tasks;
    out_.mode = Mode::kTasks;
  }
  out_.fallback_blend = beta;
  if (collision_latched_) {
    collision_reaction_torque(in, tau_contact, tau);
    out_.mode = Mode::kCollisionReaction;
  }

  if (!tau.allFinite()) {
    // Cannot happen with finite inputs and a finite model; kept as the last line of defence.
    safe_hold(static_cast<std::uint32_t>(Flag::kInputNonFinite), in, true);
    return;
  }
  out_.tau_command = tau;
  out_.status.saturated_joints =
      saturate_torque(params_.tau_max, config_.safety.torque_scale, tau, out_.tau);
  if (out_.status.saturated_joints != 0) out_.status.set(Flag::kTorqueSaturated);

  // Observer (eq. 21), see observer.hpp for the torque timing.
  const Vec7 b = coriolis_transposed_ - mws_.g - tau_contact;
  const Vec7& p = proj_.momentum;  // M qd
  Vec7 tau_int = out_.tau;         // first cycle after start(): nothing held before
  if (have_tau_prev_) {
    if (config_.observer.torque_timing == ObserverTorqueTiming::kHeld) {
      tau_int = tau_prev_;
    } else if (config_.observer.discretization == ObserverDiscretization::kTrapezoid) {
      tau_int = 0.5 * (out_.tau + tau_prev_);
    }
  }
  const bool resync = resync_observer_;
  if (resync) {
    observer_reanchor(config_.observer, observer_, p);
    resync_observer_ = false;
  } else {
    observer_update(config_.observer, observer_, p, tau_int, b, in.dt);
  }
  if (config_.collision.enabled)
    update_collision(in, p, tau_int, b, f_f, resync || !have_tau_prev_);
  tau_prev_ = out_.tau;
  have_tau_prev_ = true;
  out_.residual = observer_.r;
  out_.tau_ext_estimate = -observer_.r;

  // The model acceleration of the coming interval for the next cycle's plausibility check.
  if (config_.sensing.plausibility || config_.sensing.estimator) {
    sensing_predict(config_.sensing, sensing_, proj_.M_factor, out_.tau, observer_.r,
                    Vec7(-mws_.g - tau_contact - coriolis_));
  }

  q_last_valid_ = in.q;
  g_last_valid_ = mws_.g;
}

// ---------------------------------------------------------------------------
template <class Stack>
Config<Stack> default_config() noexcept {
  Config<Stack> c{};
  c.null_space.q_d = StackDefaults<Stack>::null_space_q_d();
  c.basis.ott_columns = StackDefaults<Stack>::ott_columns();
  // Targets: the task points at q_d (regulation about the start pose).
  model::Workspace ws{};
  model::update_kinematics(model::nominal_params(), ws, c.null_space.q_d);
  const auto& tip = ws.frame[model::index(model::Frame::kTool)];
  const auto& wrist = ws.frame[model::index(model::Frame::kWrist)];
  for (std::size_t t = 0; t < c.tasks.size(); ++t) {
    const TaskSpec& s = Stack::kTables.tasks[t];
    TaskConfig& tc = c.tasks[t];
    switch (s.kind) {
      case TaskKind::kPosition:
        tc.gains.kp = Vec3::Constant(625.0);
        tc.gains.kd = Vec3::Constant(50.0);
        tc.target.x_d = s.point == TaskPoint::kToolTip ? tip.p : wrist.p;
        break;
      case TaskKind::kOrientation:
        tc.gains.kp = Vec3::Constant(400.0);
        tc.gains.kd = Vec3::Constant(40.0);
        tc.target.R_d = tip.R;
        break;
      case TaskKind::kForce:
        tc.gains.kf_p = 0.08;
        tc.gains.kf_i = 0.5;
        tc.gains.kf_d = 40.0;
        tc.gains.force_integral_limit = 20.0;
        tc.target.f_d = -5.0;
        tc.target.x_d = tip.p;
        break;
    }
  }
  return c;
}

}  // namespace lwrctl::firmware
