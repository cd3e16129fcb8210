#pragma once
// The controller-observer of Karami et al. (2019): prioritized force, position
// and orientation tasks with projected Jacobians (eq. 6-15), null-space
// compliance (eq. 26), the torque law (eq. 19) and the generalized-momentum
// observer (eq. 21), plus the safety layer (saturation, monitoring, input guard,
// damped least squares, section 5.4 fallback). docs/controller.md has the design.
//
// Usage (one instance per arm; fixed size, no heap, no exceptions, no clocks):
//
//   using namespace lwrctl::firmware;
//   Controller<CaseIII> ctrl(lwrctl::model::nominal_params());
//   Config<CaseIII> cfg = default_config<CaseIII>();   // then set targets/gains
//   if (ctrl.configure(cfg) != Status::kOk) ...;
//   if (ctrl.start(q0, qd0, f0) != Status::kOk) ...;  // observer p(0) = M(q0) qd0
//   every cycle: const Output<CaseIII>& out = ctrl.step({q, qd, f_tip, dt});  // apply out.tau
//
// Sign conventions (docs/architecture.md): M qdd + C qd + g = tau - tau_ext - J_f^T f_f;
// r -> -tau_ext; f_f (Input::f_tip) is the force the ROBOT applies to the environment.
#include <array>
#include <cstdint>

#include "lwrctl/firmware/collision.hpp"
#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/observer.hpp"
#include "lwrctl/firmware/paper_cases.hpp"
#include "lwrctl/firmware/projection.hpp"
#include "lwrctl/firmware/safety.hpp"
#include "lwrctl/firmware/sensing.hpp"
#include "lwrctl/firmware/status.hpp"
#include "lwrctl/firmware/task_law.hpp"
#include "lwrctl/firmware/task_stack.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::firmware {

// Measurements of one control cycle.
struct Input {
  Vec7 q = Vec7::Zero();      // joint positions [rad]
  Vec7 qd = Vec7::Zero();     // joint velocities [rad/s]
  Vec3 f_tip = Vec3::Zero();  // force the ROBOT applies to the environment at the tool
                              // tip, base frame [N] (negative z when pressing down)
  double dt = 1e-3;           // time elapsed since the previous cycle (or start()) [s]
  // Freshness from the I/O layer (e.g. a drive's feedback PDO that did not arrive this
  // cycle): bit j = q_j and qd_j of joint j+1 are new measurements; force_fresh = f_tip
  // is. Stale data is never used as if it were new (docs/controller.md, "Stale data").
  std::uint8_t joints_fresh = 0x7F;
  bool force_fresh = true;
};

template <class Stack>
struct Output {
  Vec7 tau = Vec7::Zero();               // torque to apply (saturated) [N m]
  Vec7 tau_command = Vec7::Zero();       // torque before saturation [N m]
  Vec7 residual = Vec7::Zero();          // observer residual r_k after this cycle (eq. 21)
  Vec7 tau_ext_estimate = Vec7::Zero();  // -r_k: estimated accidental external torque
  // Per task (flat task index): position: x_d - x (only the task's axes, others 0) [m];
  // orientation: eps_de, vector part of the quaternion of R_d R_e^T (shortest) ;
  // force: [0] = f~ = f_d - f_f [N].
  std::array<Vec3, static_cast<std::size_t>(Stack::kNumTasks)> task_error{};
  // Per task: measured task velocity Jbar_i qd on the task's rows (same layout).
  std::array<Vec3, static_cast<std::size_t>(Stack::kNumTasks)> task_velocity{};
  double force_error = 0.0;              // f~ of the first force task (0 if none) [N]
  double force_integral = 0.0;           // int f~ dt of the first force task [N s]
  Vec7 null_space_error = Vec7::Zero();  // q_d - q (eq. 26) [rad]
  // Singularity measure of each main level (smallest Cholesky pivot of
  // Jbar_i M^-1 Jbar_i^T, see DlsConfig) and which basis each level used.
  std::array<double, static_cast<std::size_t>(Stack::kMainLevels)> singularity_measure{};
  std::array<BasisMethod, static_cast<std::size_t>(Stack::kMainLevels)> basis{};
  double fallback_blend = 0.0;  // 0 = eq. 19 tasks, 1 = joint impedance (section 5.4)
  // Gain shaping of the explicit joint-space loops (config.hpp, limits): the smallest
  // factor on a null-space mode's configured gains this cycle (1 = eq. 26 as
  // configured), and per joint the factor on the fallback's joint impedance.
  double null_space_gain_scale = 1.0;
  Vec7 joint_gain_scale = Vec7::Ones();
  CollisionReport collision{};  // collision.hpp (issue 12)
  Mode mode = Mode::kNotStarted;
  StatusFlags status{};
};

template <class Stack>
class Controller {
 public:
  using StackType = Stack;
  using ConfigType = Config<Stack>;
  using OutputType = Output<Stack>;
  static constexpr int kNumTasks = Stack::kNumTasks;

  explicit Controller(const model::Params& params) noexcept;

  // Validates and stores the configuration (gains, targets, limits). Not real-time
  // critical but heap-free too. Accepted: resets the controller to "not started" (start()
  // again). Refused: changes nothing; a running controller keeps running on the
  // configuration it had.
  [[nodiscard]] Status configure(const Config<Stack>& config) noexcept;

  // Arms the controller at the measured state: observer p(0) = M(q0) qd0, r(0) = 0,
  // force integrators zero, fallback off. Checks the inputs and that no task is singular
  // at q0 (the loops' gains are shaped in every cycle, config.hpp limits).
  [[nodiscard]] Status start(const Vec7& q0, const Vec7& qd0, const Vec3& f0) noexcept;

  // Changes the task set points between cycles (validated like configure()).
  [[nodiscard]] Status set_targets(
      const std::array<TaskTarget, static_cast<std::size_t>(Stack::kNumTasks)>& targets) noexcept;
  // Changes the null-space desired configuration q_d between cycles.
  [[nodiscard]] Status set_null_space_target(const Vec7& q_d) noexcept;

  // One control cycle. Never allocates, never produces a non-finite torque; the
  // returned reference stays valid until the next call.
  const Output<Stack>& step(const Input& in) noexcept;

  // Leaves the latched fault of stale data (Mode::kFault) after the cause is removed:
  // the next cycle with fresh, valid data resumes the tasks (the observer re-anchored).
  // No effect when no fault is latched. The only way out of kFault.
  void clear_fault() noexcept;
  [[nodiscard]] bool fault_latched() const noexcept { return fault_latched_; }
  // Ends a latched collision reaction (collision.hpp): the next cycle resumes the tasks
  // from where the arm is (the task targets are unchanged). No effect without one.
  void clear_collision() noexcept;

  [[nodiscard]] const Config<Stack>& config() const noexcept { return config_; }
  [[nodiscard]] const model::Params& params() const noexcept { return params_; }
  // Internals of the last valid cycle (projected Jacobians, bases, ...), for tests and logs.
  [[nodiscard]] const Projection<Stack>& projection() const noexcept { return proj_; }
  [[nodiscard]] const model::Workspace& model_workspace() const noexcept { return mws_; }
  [[nodiscard]] const MomentumObserver& observer() const noexcept { return observer_; }
  [[nodiscard]] const SensingState& sensing() const noexcept { return sensing_; }
  [[nodiscard]] bool started() const noexcept { return started_; }

 private:
  void cycle(const Input& in) noexcept;    // step() without the bookkeeping of prev_saturated_
  void process(const Input& in) noexcept;  // a cycle on a guarded, plausible input
  // eq. 19 with all levels; tau_contact = J_f^T f_f.
  void compute_task_torque(const Input& in, const Vec7& tau_contact, Vec7& tau_tasks) noexcept;
  // Section 5.4 joint impedance.
  void compute_impedance_torque(const Input& in, const Vec7& tau_contact, Vec7& tau_imp) noexcept;
  void fill_jacobians() noexcept;
  // qd_trusted: in.qd may be braked on if it is inside the guard; only the joints of
  // `brake_joints` (bit j) are braked (a joint without fresh data gets none).
  // reset_sensing: forget the plausibility state (the next valid cycle is taken as it is);
  // false for a broken channel, whose disagreement must keep the hold.
  void safe_hold(std::uint32_t reason, const Input& in, bool qd_trusted,
                 std::uint8_t brake_joints = 0x7F, bool reset_sensing = true) noexcept;
  // Collision pipeline after the observers (collision.hpp): classify, isolate,
  // identify, latch the reaction.
  // `anchor`: no valid interval to integrate this cycle (the first cycle after start(),
  // or the compensation observer was re-anchored). `f_f`: the cycle's intentional contact
  // force (eq. 1), as process() split it from in.f_tip.
  void update_collision(const Input& in, const Vec7& p, const Vec7& tau_int, const Vec7& b,
                        const Vec3& f_f, bool anchor) noexcept;
  // The latched reaction's torque (reflex / stop / hold).
  void collision_reaction_torque(const Input& in, const Vec7& tau_contact, Vec7& tau) noexcept;
  // The ladder for stale data (SafetyConfig::stale_*): true if it produced the output.
  [[nodiscard]] bool handle_stale(const Input& in) noexcept;
  void remember_position(const Vec7& q, bool in_guard) noexcept;
  // Per-joint factors of the joint-space loops from the last valid M (config.hpp, limits).
  [[nodiscard]] Vec7 joint_loop_scale(const Vec7& damping, const Vec7& stiffness,
                                      double dt) const noexcept;
  // The input guard failed only on joint readings a glitch could explain (cycle()).
  [[nodiscard]] bool glitch_may_explain(std::uint32_t bad, const Input& in) const noexcept;

  model::Params params_;
  model::Workspace mws_{};
  Config<Stack> config_{};
  Projection<Stack> proj_{};
  MomentumObserver observer_{};
  FallbackState fallback_{};
  Output<Stack> out_{};
  // Point Jacobians of this cycle (6x7 geometric, base frame) and their derivatives.
  Mat67 J_tip_ = Mat67::Zero(), Jdot_tip_ = Mat67::Zero();
  Mat67 J_wrist_ = Mat67::Zero(), Jdot_wrist_ = Mat67::Zero();
  std::array<double, static_cast<std::size_t>(Stack::kNumTasks)> force_integral_{};
  Vec7 tau_prev_ = Vec7::Zero();  // torque output of the previous cycle (held since)
  // Joints clipped in the previous cycle's output: the anti-windup of eq. 23 reads it.
  std::uint8_t prev_saturated_ = 0;
  bool have_tau_prev_ = false;
  bool resync_observer_ = false;
  Vec7 q_last_valid_ = Vec7::Zero();
  // Position of the previous cycle, if it was inside the guard: the reference of the
  // velocity plausibility check and of the safe-hold brake.
  Vec7 q_prev_ = Vec7::Zero();
  bool q_prev_ok_ = false;
  SensingState sensing_{};            // plausibility of q and qd (sensing.hpp)
  EstimatorGains estimator_gains_{};  // the estimator's gains (configure(), sensing.hpp)
  Vec3 force_bias_ = Vec3::Zero();    // tared at start() (SensorModel::tare_force_at_start)
  int stale_cycles_ = 0;              // consecutive cycles with stale joint or force data
  bool fault_latched_ = false;
  // Collision pipeline (collision.hpp).
  MomentumObserver det_observer_{};
  ObserverConfig det_observer_config_{};  // config_.observer with K = detection_gain
  Vec7 r_det_low_ = Vec7::Zero();         // low pass of r_det at impact_corner
  Vec7 inertia_torque_ = Vec7::Zero();    // |M| |qdd_cmd| of the last cycle, per joint
  bool noise_at_pose_ = false;            // CollisionConfig::noise_row_bound set (configure())
  bool window_friction_ = false;          // velocity_window_friction set: the stop counters run
  MarginHold margin_hold_{};              // the levels' margins of the last cycles
  // The velocity-window test (CollisionConfig::velocity_window; collision.hpp): its ring,
  // the noise sigma_W per joint and z (configure()).
  VelocityWindow velocity_window_{};
  Vec7 window_noise_ = Vec7::Zero();
  double window_sigmas_ = 0.0;
  double since_start_ = 0.0;            // [s], for startup_blanking
  Vec7 collision_base_ = Vec7::Zero();  // r_det_low_ latched at an impact's onset
  IsolationSweep isolation_{};          // the contact fit, one link per cycle of an event
  // The tool sensor's accidental force on the robot through K_det's filter, its low pass
  // at impact_corner and the baseline latched at an onset (as r_det, r_det_low_ and
  // collision_base_): ToolForce of the isolation (collision.hpp).
  Vec3 tool_det_ = Vec3::Zero(), tool_low_ = Vec3::Zero(), tool_base_ = Vec3::Zero();
  ContactClass contact_class_ = ContactClass::kNone;
  bool collision_latched_ = false;
  bool holding_ = false;          // reaction finished: joint-impedance hold at hold_anchor_
  double since_detection_ = 0.0;  // [s]
  double reaction_time_ = 0.0;    // [s] since the reaction was latched
  Vec7 hold_anchor_ = Vec7::Zero();
  Vec7 g_last_valid_ = Vec7::Zero();
  Vec7 coriolis_ = Vec7::Zero();             // C qd of the cycle (process())
  Vec7 coriolis_transposed_ = Vec7::Zero();  // C^T qd of the cycle
  bool configured_ = false;
  bool started_ = false;
};

// Defaults for a stack: gains of the reference runs (position 625/50, orientation
// 400/40, force kf_p 0.08, kf_i 0.5, kf_d 40 against a stiff environment), K_obs = 50,
// trapezoid observer, q_d and Ott column sets from StackDefaults<Stack> (config.hpp:
// generic for any stack; paper_cases.hpp specializes it for the paper's cases), and
// the task targets at the task points of q_d.
template <class Stack>
[[nodiscard]] Config<Stack> default_config() noexcept;

// The three cases are compiled once into lwrctl_firmware (firmware/src/controller_case_*.cpp);
// every user links them instead of compiling its own copy.
extern template class Controller<CaseI>;
extern template class Controller<CaseII>;
extern template class Controller<CaseIII>;

}  // namespace lwrctl::firmware

#include "lwrctl/firmware/controller_impl.hpp"  // IWYU pragma: export
