#pragma once
// Definitions of Controller<Stack> (included by controller.hpp; the three paper
// cases are instantiated once in firmware/src/controller_case_*.cpp).
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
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

template <class Stack>
[[nodiscard]] bool valid_targets(
    const std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)>& t) noexcept {
  for (std::size_t i = 0; i < t.size(); ++i) {
    const auto& x = t[i];
    if (!x.x_d.allFinite() || !x.xd_d.allFinite() || !x.xdd_d.allFinite() ||
        !std::isfinite(x.f_d))
      return false;
    if (Stack::kTables.tasks[i].kind == TaskKind::kOrientation && !is_rotation(x.R_d)) return false;
  }
  return true;
}

}  // namespace detail

template <class Stack>
Controller<Stack>::Controller(const model::Params& params) noexcept : params_(params) {}

template <class Stack>
Status Controller<Stack>::configure(const Config<Stack>& c) noexcept {
  configured_ = false;
  started_ = false;
  using detail::finite_nonneg;
  for (std::size_t i = 0; i < c.tasks.size(); ++i) {
    const auto& g = c.tasks[i].gains;
    if (!finite_nonneg(g.kp) || !finite_nonneg(g.kd) || !finite_nonneg(g.kf_p) ||
        !finite_nonneg(g.kf_i) || !finite_nonneg(g.kf_d) || !finite_nonneg(g.force_integral_limit))
      return Status::kInvalidGain;
  }
  std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)> targets{};
  for (std::size_t i = 0; i < c.tasks.size(); ++i) targets[i] = c.tasks[i].target;
  if (!detail::valid_targets<Stack>(targets)) return Status::kInvalidTarget;
  if (!c.null_space.q_d.allFinite()) return Status::kInvalidTarget;
  if (!finite_nonneg(c.null_space.stiffness) || !finite_nonneg(c.null_space.damping))
    return Status::kInvalidGain;
  if (!c.observer.gain.allFinite() || (c.observer.gain.array() <= 0.0).any())
    return Status::kInvalidGain;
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
      !finite_nonneg(f.blend_in_time) || !finite_nonneg(f.blend_out_time) ||
      !finite_nonneg(f.stiffness) || !finite_nonneg(f.damping))
    return Status::kInvalidGain;
  const auto& s = c.safety;
  if (!(s.torque_scale > 0.0 && s.torque_scale <= 1.0) || !finite_nonneg(s.joint_limit_margin) ||
      !finite_nonneg(s.q_invalid_margin) || !(s.qd_invalid_factor >= 1.0) ||
      !(s.f_max > 0.0) || !(s.dt_max > 0.0) || !std::isfinite(s.qd_invalid_factor) ||
      !std::isfinite(s.f_max) || !std::isfinite(s.dt_max))
    return Status::kInvalidGain;
  if (!(c.nominal_dt > 0.0) || !std::isfinite(c.nominal_dt)) return Status::kInvalidGain;
  config_ = c;
  configured_ = true;
  out_ = Output<Stack>{};
  out_.status.set(Flag::kNotStarted);
  return Status::kOk;
}

template <class Stack>
Status Controller<Stack>::set_targets(
    const std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)>& targets) noexcept {
  if (!configured_) return Status::kNotConfigured;
  if (!detail::valid_targets<Stack>(targets)) return Status::kInvalidTarget;
  for (std::size_t i = 0; i < targets.size(); ++i) config_.tasks[i].target = targets[i];
  return Status::kOk;
}

template <class Stack>
Status Controller<Stack>::set_null_space_target(const Vec7& q_d) noexcept {
  if (!configured_) return Status::kNotConfigured;
  if (!q_d.allFinite()) return Status::kInvalidTarget;
  config_.null_space.q_d = q_d;
  return Status::kOk;
}

template <class Stack>
void Controller<Stack>::fill_jacobians() noexcept {
  // Tool tip = origin of the model's tool frame; wrist = origin of DH frame 5.
  const Vec3 zero = Vec3::Zero();
  model::point_jacobian(mws_, model::Frame::kTool, zero, J_tip_);
  model::point_jacobian_dot(mws_, model::Frame::kTool, zero, Jdot_tip_);
  model::point_jacobian(mws_, model::Frame::kWrist, zero, J_wrist_);
  model::point_jacobian_dot(mws_, model::Frame::kWrist, zero, Jdot_wrist_);
  proj_.M = mws_.M;
  proj_.M_dot = mws_.C + mws_.C.transpose();  // dM/dt = C + C^T (Christoffel C)
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    (
        [&] {
          auto& L = proj_.template level<static_cast<int>(I)>();
          using LW = std::remove_reference_t<decltype(L)>;
          int first = 0;
          for (std::size_t l = 0; l < I; ++l) first += Stack::kDims[l];
          for (int k = 0; k < LW::kDim; ++k) {
            const RowSpec& row = Stack::kTables.rows[static_cast<std::size_t>(first + k)];
            const bool tip = row.point == TaskPoint::kToolTip;
            L.J.row(k) = (tip ? J_tip_ : J_wrist_).row(row.component);
            L.Jdot.row(k) = (tip ? Jdot_tip_ : Jdot_wrist_).row(row.component);
          }
        }(),
        ...);
  }(std::make_index_sequence<static_cast<std::size_t>(Stack::kMainLevels)>{});
}

template <class Stack>
Status Controller<Stack>::start(const Vec7& q0, const Vec7& qd0, const Vec3& f0) noexcept {
  started_ = false;
  if (!configured_) return Status::kNotConfigured;
  if (check_input(params_, config_.safety, q0, qd0, f0, config_.nominal_dt) != 0u)
    return Status::kInvalidInput;
  model::update_dynamics(params_, mws_, q0, qd0);
  fill_jacobians();
  (void)project<Stack>(config_.basis, config_.dls, proj_);
  // Stability of the explicit null-space damping: dt * lambda_max(Lambda_r^-1 B_r) < 2
  // with B_r = Z D Z^T (section "facts" of issue 3; joint 7's tiny null-space inertia).
  {
    constexpr int Nr = Stack::kNullDim;
    const auto& n = proj_.null;
    const Mat<Nr, Nr> B = n.Z * config_.null_space.damping.asDiagonal() * n.Z.transpose();
    // lambda_max(Lambda^-1 B) = lambda_max(L^-1 B L^-T) with Lambda = L L^T.
    Mat<Nr, Nr> Linv;
    solve_columns(n.Lambda_llt.matrixL(), Mat<Nr, Nr>::Identity(), Linv);
    const Mat<Nr, Nr> S = Linv * B * Linv.transpose();
    Eigen::SelfAdjointEigenSolver<Mat<Nr, Nr>> es(S, Eigen::EigenvaluesOnly);
    if (es.info() == Eigen::Success && es.eigenvalues().maxCoeff() * config_.nominal_dt >= 2.0)
      return Status::kNullSpaceUnstable;
  }
  bool singular = false;
  [&]<std::size_t... I>(std::index_sequence<I...>) {
    ((singular = singular || proj_.template level<static_cast<int>(I)>().damped), ...);
  }(std::make_index_sequence<static_cast<std::size_t>(Stack::kMainLevels)>{});
  if (singular) return Status::kSingularStart;

  observer_start(observer_, mws_.M, qd0);  // p(0) = M(q0) qd0, r(0) = 0
  have_tau_prev_ = false;
  resync_observer_ = false;
  fallback_reset(fallback_);
  force_integral_.fill(0.0);
  q_last_valid_ = q0;
  g_last_valid_ = mws_.g;
  out_ = Output<Stack>{};
  out_.mode = Mode::kTasks;
  started_ = true;
  (void)f0;
  return Status::kOk;
}

template <class Stack>
Vec3 Controller<Stack>::intentional_contact_force(const Vec3& f_tip) const noexcept {
  // J_f^T f_f with J_f = the force-task rows of the translational tool-tip Jacobian
  // equals J_tip^T (f_tip masked to the force axes).
  switch (config_.contact_force) {
    case ContactForce::kFullVector:
      return f_tip;
    case ContactForce::kForceTaskAxes: {
      Vec3 f = Vec3::Zero();
      for (int c = 0; c < 3; ++c)
        if ((Stack::kForceAxes >> c) & 1u) f(c) = f_tip(c);
      return f;
    }
    case ContactForce::kOff:
      break;
  }
  return Vec3::Zero();
}

template <class Stack>
void Controller<Stack>::safe_hold(std::uint32_t reason, const Vec7& qd) noexcept {
  // Defined safe output: the gravity torque of the last valid configuration plus a
  // joint brake, the fallback's joint damping on the measured velocity clipped to the
  // velocity limits (bounded, so a velocity glitch cannot command a large torque, and
  // absent when qd is not finite); then saturated. Without the brake an arm that
  // entered safe hold at speed would swing on freely.
  // Observer, integrators and fallback state are frozen.
  out_.status.bits |= reason;
  Vec7 tau = g_last_valid_;
  if (qd.allFinite())
    tau -= config_.fallback.damping.cwiseProduct(
        qd.cwiseMax(-params_.qd_max).cwiseMin(params_.qd_max));
  out_.tau_command = tau;
  out_.status.saturated_joints =
      saturate_torque(params_.tau_max, config_.safety.torque_scale, tau, out_.tau);
  if (out_.status.saturated_joints != 0) out_.status.set(Flag::kTorqueSaturated);
  out_.mode = Mode::kSafeHold;
  // The arm moved under a torque the observer did not integrate: re-anchor it at the
  // next valid cycle so r continues instead of jumping.
  resync_observer_ = true;
}

template <class Stack>
void Controller<Stack>::compute_task_torque(const Input& in, Vec7& tau) noexcept {
  const Vec7& qd = in.qd;
  const Vec7& r = observer_.r;  // r_{k-1} (Algorithm 1)
  const bool comp = config_.observer.compensation;
  const bool integrate = fallback_.blend <= 0.0 && out_.status.saturated_joints == 0;
  tau.setZero();
  const Vec3 p_tip = mws_.frame[model::index(model::Frame::kTool)].p;
  const Vec3 p_wrist = mws_.frame[model::index(model::Frame::kWrist)].p;
  const Mat3& R_e = mws_.frame[model::index(model::Frame::kTool)].R;
  bool first_force = true;
  bool clamped = false;

  [&]<std::size_t... I>(std::index_sequence<I...>) {
    (
        [&] {
          constexpr int i = static_cast<int>(I);
          auto& L = proj_.template level<i>();
          using LW = std::remove_reference_t<decltype(L)>;
          constexpr int N = LW::kDim;
          int first = 0;
          for (std::size_t l = 0; l < I; ++l) first += Stack::kDims[l];
          const Mat<N, 1> xd_bar = L.Jbar * qd;  // measured task velocity, decoupled coords
          Mat<N, 1> acc;
          for (int k = 0; k < N; ++k) {
            const RowSpec& row = Stack::kTables.rows[static_cast<std::size_t>(first + k)];
            const std::size_t t = row.task;
            const TaskConfig& tc = config_.tasks[t];
            const int c = row.component % 3;
            out_.task_velocity[t](row.task_row) = xd_bar(k);
            switch (row.kind) {
              case TaskKind::kPosition: {  // eq. 24, damping the measured velocity
                const Vec3& x = row.point == TaskPoint::kToolTip ? p_tip : p_wrist;
                const double e = tc.target.x_d(c) - x(c);
                out_.task_error[t](row.task_row) = e;
                acc(k) = tc.target.xdd_d(c) + tc.gains.kp(c) * e +
                         tc.gains.kd(c) * (tc.target.xd_d(c) - xd_bar(k));
                break;
              }
              case TaskKind::kOrientation: {  // eq. 25
                const Vec3 eps = orientation_error(tc.target.R_d, R_e);
                out_.task_error[t](row.task_row) = eps(c);
                acc(k) = tc.gains.kp(c) * eps(c) - tc.gains.kd(c) * xd_bar(k);
                break;
              }
              case TaskKind::kForce: {  // eq. 23: PI on f~ with anti-windup, damping on xd_f
                const double fe = tc.target.f_d - in.f_tip(c);
                double& integral = force_integral_[t];
                if (integrate) integral += fe * in.dt;
                const double lim = tc.gains.force_integral_limit;
                if (integral > lim || integral < -lim) {
                  integral = integral > lim ? lim : -lim;
                  clamped = true;
                }
                out_.task_error[t](0) = fe;
                if (first_force) {
                  out_.force_error = fe;
                  out_.force_integral = integral;
                  first_force = false;
                }
                acc(k) = tc.gains.kf_p * fe + tc.gains.kf_i * integral - tc.gains.kf_d * xd_bar(k);
                break;
              }
            }
          }
          if (comp) acc += observer_compensation(L, r);
          add_level_torque(L, acc, qd, tau);
          out_.singularity_measure[I] = L.singularity;
          out_.basis[I] = L.basis;
          if (L.damped) out_.status.set(Flag::kSingular);
          if (L.basis == BasisMethod::kSvd) out_.status.set(Flag::kBasisSvd);
        }(),
        ...);
  }(std::make_index_sequence<static_cast<std::size_t>(Stack::kMainLevels)>{});
  if (clamped) out_.status.set(Flag::kForceIntegralClamped);

  // Level r: eq. 26 in eq. 19 (task_law.hpp).
  const Vec7 q_err = config_.null_space.q_d - in.q;
  out_.null_space_error = q_err;
  add_null_space_torque(proj_.null, mws_.C, qd, q_err, config_.null_space, tau);

  // eq. 19: + J_f^T f_f + C qd + g
  tau.noalias() += J_tip_.template topRows<3>().transpose() * intentional_contact_force(in.f_tip);
  tau.noalias() += mws_.C * qd;
  tau += mws_.g;
}

template <class Stack>
void Controller<Stack>::compute_impedance_torque(const Input& in, Vec7& tau) noexcept {
  Vec7 gc = mws_.g;
  gc.noalias() += J_tip_.template topRows<3>().transpose() * intentional_contact_force(in.f_tip);
  tau = joint_impedance_torque(config_.fallback, fallback_.q_anchor, in.q, in.qd, gc);
}

template <class Stack>
const Output<Stack>& Controller<Stack>::step(const Input& in) noexcept {
  const std::uint8_t prev_saturated = out_.status.saturated_joints;
  out_.status = StatusFlags{};
  out_.status.saturated_joints = prev_saturated;  // read by the anti-windup, then rewritten
  if (!started_) {
    out_.status.saturated_joints = 0;
    out_.status.set(Flag::kNotStarted);
    out_.tau.setZero();
    out_.tau_command.setZero();
    out_.mode = Mode::kNotStarted;
    return out_;
  }
  if (!config_.observer.compensation) out_.status.set(Flag::kObserverCompensationOff);
  const std::uint32_t bad = check_input(params_, config_.safety, in.q, in.qd, in.f_tip, in.dt);
  if (bad != 0u) {
    out_.status.saturated_joints = 0;
    safe_hold(bad, in.qd);
    return out_;
  }
  monitor_joints(params_, config_.safety, in.q, in.qd, out_.status);

  model::update_dynamics(params_, mws_, in.q, in.qd);
  fill_jacobians();
  (void)project<Stack>(config_.basis, config_.dls, proj_);

  // Fallback decision on the estimate of the previous cycle, -r_{k-1}.
  const Vec7 tau_ext_prev = -observer_.r;
  if (fallback_update(config_.fallback, fallback_, tau_ext_prev, in.q, in.dt))
    out_.status.set(Flag::kExternalTorqueHigh);

  Vec7 tau = Vec7::Zero();
  Vec7 tau_tasks = Vec7::Zero();
  compute_task_torque(in, tau_tasks);
  const double beta = fallback_.blend;
  if (beta > 0.0) {
    Vec7 tau_imp;
    compute_impedance_torque(in, tau_imp);
    tau = (1.0 - beta) * tau_tasks + beta * tau_imp;
    out_.status.set(Flag::kFallback);
    out_.mode = beta >= 1.0 ? Mode::kImpedance
                            : (fallback_.engaged ? Mode::kToImpedance : Mode::kToTasks);
  } else {
    tau = tau_tasks;
    out_.mode = Mode::kTasks;
  }
  out_.fallback_blend = beta;

  if (!tau.allFinite()) {
    // Cannot happen with finite inputs and a finite model; kept as the last line of defence.
    out_.status.saturated_joints = 0;
    safe_hold(static_cast<std::uint32_t>(Flag::kInputNonFinite), in.qd);
    return out_;
  }
  out_.tau_command = tau;
  out_.status.saturated_joints =
      saturate_torque(params_.tau_max, config_.safety.torque_scale, tau, out_.tau);
  if (out_.status.saturated_joints != 0) out_.status.set(Flag::kTorqueSaturated);

  // Observer (eq. 21), see observer.hpp for the torque timing.
  Vec7 b = mws_.C.transpose() * in.qd;
  b -= mws_.g;
  b.noalias() -= J_tip_.template topRows<3>().transpose() * intentional_contact_force(in.f_tip);
  const Vec7 p = mws_.M * in.qd;
  if (resync_observer_) {
    observer_reanchor(config_.observer, observer_, p);
    resync_observer_ = false;
  } else {
    Vec7 tau_int = out_.tau;  // first cycle after start(): nothing held before
    if (have_tau_prev_) {
      if (config_.observer.torque_timing == ObserverTorqueTiming::kHeld) {
        tau_int = tau_prev_;
      } else if (config_.observer.discretization == ObserverDiscretization::kTrapezoid) {
        tau_int = 0.5 * (out_.tau + tau_prev_);
      }
    }
    observer_update(config_.observer, observer_, p, tau_int, b, in.dt);
  }
  tau_prev_ = out_.tau;
  have_tau_prev_ = true;
  out_.residual = observer_.r;
  out_.tau_ext_estimate = -observer_.r;

  q_last_valid_ = in.q;
  g_last_valid_ = mws_.g;
  return out_;
}

// ---------------------------------------------------------------------------
template <class Stack>
Config<Stack> default_config() noexcept {
  Config<Stack> c{};
  const double pi = std::numbers::pi;
  if constexpr (std::is_same_v<Stack, CaseII>) {
    c.null_space.q_d << 0, pi / 6, 0, -pi / 2, pi / 6, -pi / 3, 0;
  } else {
    c.null_space.q_d << 0, pi / 6, 0, -pi / 2, 0, pi / 3, 0;
  }
  // Ott column sets (bit j = joint j+1), chosen by a sampling study of the worst
  // sigma_min(J_a)/sigma_min(J) (docs/controller.md).
  if constexpr (std::is_same_v<Stack, CaseI> || std::is_same_v<Stack, CaseIII>) {
    c.basis.ott_columns = {0x0B, 0x3B};  // {1,2,4}, {1,2,4,5,6}
  } else if constexpr (std::is_same_v<Stack, CaseII>) {
    c.basis.ott_columns = {0x5B, 0x7B};  // {1,2,4,5,7}, {1,2,4,5,6,7}
  } else {
    // Generic: first m joints of the order 1,2,4,5,6,7,3 (joints 1-3 meet at the shoulder).
    constexpr std::array<int, 7> order = {0, 1, 3, 4, 5, 6, 2};
    for (int i = 0; i < Stack::kMainLevels; ++i) {
      std::uint8_t mask = 0;
      for (int k = 0; k < Stack::aug_dim(i); ++k)
        mask = static_cast<std::uint8_t>(mask | (1u << order[static_cast<std::size_t>(k)]));
      c.basis.ott_columns[static_cast<std::size_t>(i)] = mask;
    }
  }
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
