#pragma once
// Configuration of the controller-observer, set before the control loop
// (Controller::configure). All quantities SI, base frame.
#include <array>
#include <cstdint>
#include <numbers>

#include "lwrctl/firmware/collision.hpp"
#include "lwrctl/firmware/sensing.hpp"
#include "lwrctl/firmware/task_stack.hpp"

namespace lwrctl::firmware {

// Gains of one task. Only the fields of the task's kind are used; for position
// and orientation tasks only the entries of the task's axes are used.
struct TaskGains {
  // Position (eq. 24): xdd_c = xdd_d + kp (x_d - x) + kd (xd_d - xd) - comp,
  //   kp [1/s^2], kd [1/s] per base axis; xd is the MEASURED task velocity
  //   Jbar_i qd (eq. 24 printed as "-K_d d/dt(x_d - x)" would be anti-damping).
  // Orientation (eq. 25): wd_c = kp eps_de - kd omega_bar - comp, per base axis.
  Vec3 kp = Vec3::Zero();
  Vec3 kd = Vec3::Zero();
  // Force (eq. 23): xdd_c = kf_p f~ + kf_i int f~ dt - kf_d xd_f - comp with
  //   f~ = f_d - f_f, kf_p [(m/s^2)/N], kf_i [(m/s^2)/(N s)], kf_d [1/s].
  double kf_p = 0.0;
  double kf_i = 0.0;
  double kf_d = 0.0;
  double force_integral_limit = 0.0;  // anti-windup: |int f~ dt| <= this [N s]
};

// Set point of one task (regulation; the velocity/acceleration feed-forwards
// default to zero as in the paper).
struct TaskTarget {
  Vec3 x_d = Vec3::Zero();    // position task: desired point position [m]
  Vec3 xd_d = Vec3::Zero();   // position task: desired velocity [m/s]
  Vec3 xdd_d = Vec3::Zero();  // position task: desired acceleration [m/s^2]
  Mat3 R_d = Mat3::Identity();  // orientation task: desired tool rotation (base frame)
  double f_d = 0.0;  // force task: desired force the robot applies to the environment [N]
};

struct TaskConfig {
  TaskGains gains;
  TaskTarget target;
};

enum class ObserverDiscretization : std::uint8_t {
  kEuler,      // reply to reviewers, Algorithm 1 (pole 1 - K dt)
  kTrapezoid,  // reply to reviewers eq. (II), solved for r_k: divides by (1 + K dt / 2)
};

// Torque used for the integral over one cycle (observer.hpp).
enum class ObserverTorqueTiming : std::uint8_t {
  kHeld,        // tau_{k-1}: the torque held on the arm during the elapsed interval
  kAlgorithm1,  // Algorithm 1 literally: tau_k (Euler), (tau_k + tau_{k-1})/2 (trapezoid)
};

struct ObserverConfig {
  Vec7 gain = Vec7::Constant(50.0);  // K_obs (diagonal) [1/s], eq. 21
  ObserverDiscretization discretization = ObserverDiscretization::kTrapezoid;
  ObserverTorqueTiming torque_timing = ObserverTorqueTiming::kHeld;
  // Observer compensation -Lambda_i^-1 Jbar_i^#T r in eq. 23-25. false = the
  // paper's "without observer" runs (the residual is still computed and output).
  bool compensation = true;
};

// Null-space compliance, eq. 26. The gains are JOINT-SPACE quantities, so their
// meaning does not depend on the null-space basis Z_{r-1}:
//   K_r,p = diag(stiffness), and the damping of eq. 26 is B_r = Z D Z^T with
//   D = diag(damping), i.e. the joint damping torque -D qd projected onto the null
//   space. The resulting torque is identical for every basis.
// Stability of the sampled loop with model error and delay: see limits (below), the
// gains are shaped per mode in every cycle; configure() requires
// damping >= kMinDampingPerStiffness dt stiffness per joint.
struct NullSpaceConfig {
  Vec7 q_d = Vec7::Zero();                        // desired joint configuration [rad]
  Vec7 stiffness = Vec7::Constant(10.0);          // K_r,p diagonal [N m/rad]
  Vec7 damping = (Vec7() << 2, 2, 2, 2, 1, 1, 0.2).finished();  // D diagonal [N m s/rad]
};

// Null-space basis (eq. 8). Ott's analytic basis: J_aug,i = [J_a J_b] with J_a the
// columns in ott_columns[i] (bit j = joint j+1, popcount = rows of J_aug,i);
// Z_i = [-(J_a^-1 J_b)^T, I] in that column order. When the reciprocal condition
// number of J_a drops below svd_rcond the SVD basis is used for that cycle (the
// torque does not depend on the basis, so switching is seamless).
template <int MainLevels>
struct BasisConfig {
  std::array<std::uint8_t, static_cast<std::size_t>(MainLevels)> ott_columns{};
  double svd_rcond = 1e-3;
};

// Damped least squares (Remark 4) on Lambda_i = (Jbar_i M^-1 Jbar_i^T)^-1.
// Singularity measure s = smallest pivot of the unpivoted Cholesky factor of
// A_i = Jbar_i M^-1 Jbar_i^T (s >= lambda_min(A_i); units of A: 1/kg for
// translational rows). If s < threshold: Lambda_i = (A_i + delta^2 I)^-1 with
// delta^2 = max_damping * (1 - (s / threshold)^2), continuous in s.
struct DlsConfig {
  double threshold = 1e-3;    // [1/kg]: effective task mass above 1000 kg counts as singular
  double max_damping = 1e-3;  // delta^2 at s = 0 (caps Lambda at ~1/max_damping)
};

// Section 5.4 fallback: when max_j |tau_ext,j| / tau_ext_limit_j > 1 the main tasks
// are suspended and the arm becomes a joint impedance (Z_{r-1} = I in eq. 26,
// anchored at the configuration where the fallback engaged); after the ratio has
// stayed below exit_fraction for hold_time the tasks are blended back.
struct FallbackConfig {
  bool enabled = true;
  Vec7 tau_ext_limit = Vec7::Constant(40.0);  // [N m]
  double exit_fraction = 0.5;                 // hysteresis, in (0, 1)
  double hold_time = 0.5;                     // [s]
  double blend_in_time = 0.02;                // tasks -> impedance [s]
  double blend_out_time = 1.0;                // impedance -> tasks [s]
  Vec7 stiffness = Vec7::Constant(50.0);      // joint impedance K [N m/rad]
  Vec7 damping = (Vec7() << 5, 5, 3, 3, 1, 1, 0.2).finished();  // joint impedance D [N m s/rad]
};

// Input guard and monitoring limits. The model's Params give q_min, q_max,
// qd_max and tau_max.
struct SafetyConfig {
  double torque_scale = 1.0;        // saturate at torque_scale * tau_max
  double joint_limit_margin = 0.05;  // [rad] monitoring flag inside the limits
  double q_invalid_margin = 0.3;     // [rad] beyond the limits = sensor fault -> safe hold
  double qd_invalid_factor = 3.0;    // |qd| > factor * qd_max = sensor fault -> safe hold
  double f_max = 500.0;              // [N] |f_tip| above = sensor fault -> safe hold
  double dt_max = 0.05;              // [s] dt outside (0, dt_max] -> safe hold
  // Safe-hold brake: the torque M v / brake_time (M at the best configuration there is) on
  // the best velocity v there is (docs/controller.md, "Safe hold"), never clipped to qd_max;
  // scaled as a whole or clipped per joint to the torque limits. brake_time is the time constant of the deceleration
  // while the torque suffices; the sampled loop needs brake_time >= dt / kLoopDampingBound
  // (limits below), which configure() checks at nominal_dt.
  double brake_time = 0.02;  // [s]
  // Stale data (Input::joints_fresh / force_fresh; docs/controller.md, "Stale data"): a
  // dropout of up to stale_hold_cycles cycles repeats the previous torque (a lost PDO
  // must not jerk the arm); longer, up to stale_fault_cycles, the safe hold (gravity of
  // the last valid q, brake on the joints with fresh data); beyond, a latched fault
  // (Mode::kFault) that only clear_fault() leaves. At 1 kHz: 2 ms and 20 ms.
  int stale_hold_cycles = 2;
  int stale_fault_cycles = 20;
};

// Design of the explicit joint-space loops (null space eq. 26, the section 5.4 joint
// impedance, the collision hold; limits below has the reasoning): every mode of model
// inertia m, damping d and stiffness k at period dt is kept in
//   (d dt / m) / damping_bound + (k dt^2 / m) / stiffness_bound <= 1
// by raising the inertia the gains act on. The defaults are the design for a plant down
// to 0.6x the model's inertia and 2 cycles of delay; for_margin_and_delay() gives the
// region for another inertia margin and delay. shaping = false is the paper's law as
// printed (eq. 26 with S = I, the joint impedance with the configured gains).
struct LoopDesign {
  bool shaping = true;
  double damping_bound = 0.30;    // limits::kLoopDampingBound at the default design
  double stiffness_bound = 0.03;  // limits::kLoopStiffnessBound at the default design
  // The region for a plant down to inertia_margin x the model's and delay_cycles (0..3)
  // of delay, with the default design's gain margin of 1.26 at its corner (the loop
  // gains a plant sees scale with 1 / its inertia, the region with the analytic margin
  // of scripts/stability-margin for that delay). Invalid inputs give shaping on, bounds 0
  // (refused by configure()).
  [[nodiscard]] static LoopDesign for_margin_and_delay(double inertia_margin,
                                                       int delay_cycles) noexcept;
};

// Treatment of the measured tip force (see Config::contact_force).
enum class ContactForce : std::uint8_t {
  kOff,            // f_tip ignored; any tip contact shows up in r
  kForceTaskAxes,  // eq. 1/19/21: f_f = f_tip along the force-task axes only
  kFullVector,     // all three components of f_tip are intentional
};

template <class Stack>
struct Config {
  std::array<TaskConfig, static_cast<std::size_t>(Stack::kNumTasks)> tasks{};  // flat task index
  NullSpaceConfig null_space{};
  ObserverConfig observer{};
  BasisConfig<Stack::kMainLevels> basis{};
  DlsConfig dls{};
  FallbackConfig fallback{};
  SafetyConfig safety{};
  CollisionConfig collision{};  // collision.hpp (issue 12)
  SensorModel sensing{};        // sensing.hpp (issue 18): plausibility of q and qd
  LoopDesign loop{};            // gain shaping of the explicit joint-space loops (limits)
  // Which part of the measured tip force Input::f_tip is the intentional contact
  // force f_f of eq. 1: fed forward as J_f^T f_f (eq. 19) and excluded from the
  // observer (eq. 21). Default: the paper's reading, J_f = the force task rows
  // (n_f of them) and f_f = the measured force along those axes, so tangential
  // contact forces at the tip (friction) count as accidental and are estimated by r
  // (the paper's Fig. 6). Stacks without a force task ignore f_tip.
  ContactForce contact_force =
      Stack::kHasForceTask ? ContactForce::kForceTaskAxes : ContactForce::kOff;
  double nominal_dt = 1e-3;  // [s] the cycle time the gain ranges are judged at
};

// Accepted configuration ranges: configure() refuses anything outside them with a
// status naming the reason (docs/controller.md, "Accepted configuration", gives the
// reasoning). dt is Config::nominal_dt.
namespace limits {
// Task loops (eq. 23-25) are designed in continuous time. They behave as designed, with
// margin for a transport delay of a cycle or two, while their closed-loop poles stay
// well below the sampling rate: sqrt(kp) dt <= 0.1 and kd dt <= 0.2 (defaults at 1 kHz:
// 0.025 and 0.05). Beyond that the explicit discrete loop loses its margin and soon
// its stability.
inline constexpr double kMaxPoleTimesDt = 0.1;     // sqrt(kp) * dt
inline constexpr double kMaxDampingTimesDt = 0.2;  // kd * dt, kf_d * dt
// No command of the force task can ask for more than this acceleration at the largest
// accepted force error (f_max) or integral (force_integral_limit): 100 g, far beyond
// what the arm can do, so only a mistaken gain is refused.
inline constexpr double kMaxTaskAcceleration = 1000.0;  // [m/s^2]
// Position targets inside a sphere about the base larger than the arm's reach (1.18 m).
inline constexpr double kMaxTargetDistance = 1.5;  // [m]
inline constexpr double kMaxTargetVelocity = 5.0;   // [m/s], xd_d
// Observer (eq. 21): the discrete pole must lie in [0, 1). A negative pole makes r
// alternate sign every cycle, and the compensation feeds it straight into the torque.
// Euler: pole 1 - K dt, so K dt <= 1; trapezoid: (1 - K dt/2)/(1 + K dt/2), so K dt <= 2.
inline constexpr double kMaxEulerGainTimesDt = 1.0;
inline constexpr double kMaxTrapezoidGainTimesDt = 2.0;
// Input guard: limits that would switch it off are refused.
inline constexpr double kMaxDt = 0.1;              // dt_max [s]
inline constexpr double kMaxQInvalidMargin = 0.5;  // [rad]
inline constexpr double kMaxQdInvalidFactor = 10.0;
inline constexpr double kMaxForce = 5000.0;  // f_max [N]
inline constexpr double kMaxJointLimitMargin = 0.5;  // [rad]
inline constexpr double kMaxExternalTorqueLimit = 1000.0;  // fallback tau_ext_limit [N m]
// Explicit joint-space loops: the null space (eq. 26), the section 5.4 joint impedance
// and the safe-hold brake. They act on the arm's own inertia, which is tiny for some
// modes (joint 7: about 2.4e-4 kg m^2), so gains that suit the arm at large would make
// those modes unstable in a sampled loop. They are designed for
//   - a plant whose inertia is down to kInertiaMargin times the model's, and
//   - kDesignDelayCycles cycles of delay from measurement to torque (cyclic synchronous
//     torque applies the target at the next SYNC; a bus or sensor adds another),
// as follows. A mode of model inertia m with damping d and stiffness k at period dt has
// the loop gains b = d dt / m and k' = k dt^2 / m. The controller keeps every mode in
//   b / kLoopDampingBound + k' / kLoopStiffnessBound <= 1      (in every cycle)
// by raising the inertia the gains act on where a mode is too light for them
// (linalg::loop_gain_shaping, Output::null_space_gain_scale; per joint for the
// joint impedance and the brake, Output::joint_gain_scale), and configure() requires
//   d >= kMinDampingPerStiffness dt k   (joint-space diagonals; the ratio of a mode's
// damping to its stiffness is what the delay needs and what the shaping keeps).
// Inside this region the sampled loop (semi-implicit or zero-order-hold plant) is stable
// for every plant inertia from kInertiaMargin x the model's upwards and every delay of
// 0 to 2 cycles, with a gain margin of 1.26 at the corner (0.6 x, 2 cycles), 2.1 for
// the nominal plant with 2 cycles and 3.4 with 1 cycle (docs/controller.md, "Stability
// margin", and scripts/stability-margin). The task loops' ranges above (kp dt^2 <= 0.01,
// kd dt <= 0.2, kd >= kMinDampingPerStiffness dt kp) lie in the same region.
inline constexpr double kInertiaMargin = 0.6;
inline constexpr int kDesignDelayCycles = 2;
inline constexpr double kLoopDampingBound = 0.30;
inline constexpr double kLoopStiffnessBound = 0.03;
inline constexpr double kMinDampingPerStiffness = 4.0;
// Accepted LoopDesign bounds (a region beyond these is unstable for any delay).
inline constexpr double kMaxLoopDampingBound = 2.0;
inline constexpr double kMaxLoopStiffnessBound = 0.5;
// Physical ranges of the joint-space gains (null space, fallback) [N m/rad, N m s/rad].
inline constexpr double kMaxJointStiffness = 1e4;
inline constexpr double kMaxJointDamping = 1e3;
}  // namespace limits

inline LoopDesign LoopDesign::for_margin_and_delay(double inertia_margin,
                                                   int delay_cycles) noexcept {
  // Analytic gain margin of the default region's edge on the nominal plant (1x), per delay
  // (docs/controller.md, "Stability margin", from scripts/stability-margin); it scales with
  // the plant's inertia and inversely with the region.
  constexpr double kMarginAtNominal[4] = {6.80, 3.39, 2.10, 1.51};
  constexpr double kDesignMargin = 1.26;  // the default design's margin at (0.6x, 2 cycles)
  LoopDesign d{};
  if (!(inertia_margin > 0.0 && inertia_margin <= 1.0) || delay_cycles < 0 || delay_cycles > 3) {
    d.damping_bound = 0.0;
    d.stiffness_bound = 0.0;
    return d;
  }
  const double f =
      kMarginAtNominal[delay_cycles] * inertia_margin / kDesignMargin;
  d.damping_bound = limits::kLoopDampingBound * f;
  d.stiffness_bound = limits::kLoopStiffnessBound * f;
  return d;
}

// A non-singular, elbow-bent configuration clear of every joint limit (q2 = 30 deg,
// q4 = -90 deg, q6 = 60 deg; also the paper's q_d of Cases I and III): the generic
// default null-space target and the pose at which default_config() places the targets.
[[nodiscard]] inline Vec7 ready_pose() noexcept {
  constexpr double pi = std::numbers::pi;
  return (Vec7() << 0, pi / 6, 0, -pi / 2, 0, pi / 3, 0).finished();
}

// Defaults that depend on the stack but not on its gains: the customization point of
// default_config(). The primary template knows nothing of any particular stack; a stack
// with tuned values specializes StackDefaults (the paper's cases do, in paper_cases.hpp)
// and may derive from GenericStackDefaults for what it does not change.
template <class Stack>
struct GenericStackDefaults {
  // Null-space target q_d of eq. 26.
  [[nodiscard]] static Vec7 null_space_q_d() noexcept { return ready_pose(); }
  // Ott column set of each level (BasisConfig::ott_columns): the first aug_dim(i)
  // joints of the order 1, 2, 4, 5, 6, 7, 3 (joints 1-3 meet at the shoulder, so 3 is
  // the last to pick). Check its conditioning over the workspace of a new stack.
  [[nodiscard]] static constexpr std::array<std::uint8_t, static_cast<std::size_t>(Stack::kMainLevels)>
  ott_columns() noexcept {
    constexpr std::array<int, 7> order = {0, 1, 3, 4, 5, 6, 2};
    std::array<std::uint8_t, static_cast<std::size_t>(Stack::kMainLevels)> cols{};
    for (int i = 0; i < Stack::kMainLevels; ++i) {
      std::uint8_t mask = 0;
      for (int k = 0; k < Stack::aug_dim(i); ++k)
        mask = static_cast<std::uint8_t>(mask | (1u << order[static_cast<std::size_t>(k)]));
      cols[static_cast<std::size_t>(i)] = mask;
    }
    return cols;
  }
};

template <class Stack>
struct StackDefaults : GenericStackDefaults<Stack> {};

}  // namespace lwrctl::firmware
