#pragma once
// Return codes of the fallible calls and the per-cycle status flags of step().
#include <cstdint>

namespace lwrctl::firmware {

// Result of configure(), start(), set_targets(). [[nodiscard]] on the type makes
// every function returning it nodiscard.
enum class [[nodiscard]] Status : std::uint8_t {
  kOk,
  kNotConfigured,         // start()/step() before a successful configure()
  kInvalidGain,           // a gain/limit is negative, non-finite, or a required one is zero
  kInvalidTarget,         // non-finite target, or R_d not a rotation matrix
  kInvalidPartition,      // Ott column set: wrong count for the level, or out of range
  kInvalidInput,          // start(): non-finite or out-of-range q0, qd0, f0
  kSingularStart,         // start(): a task level is singular (DLS active) at q0
  kGainOutOfRange,        // finite, non-negative gain beyond its discrete-time bound or
                          // physical range (limits)
  kTargetOutOfRange,      // finite target outside the workspace, the joint limits or +-f_max
  kObserverUnstable,      // K_obs * nominal_dt beyond the discretization's bound
  kInvalidSafetyLimit,    // a guard limit that switches the input guard off or is unphysical
};

// A short, stable name of each status for logs and error messages.
[[nodiscard]] constexpr const char* status_name(Status s) noexcept {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kNotConfigured: return "not configured";
    case Status::kInvalidGain: return "invalid gain (negative, zero where required, or not finite)";
    case Status::kInvalidTarget: return "invalid target (not finite, or R_d not a rotation)";
    case Status::kInvalidPartition: return "invalid Ott column set";
    case Status::kInvalidInput: return "invalid input (not finite or out of range)";
    case Status::kSingularStart: return "singular task at the start configuration";
    case Status::kGainOutOfRange: return "gain beyond its discrete-time stability bound or physical range";
    case Status::kTargetOutOfRange: return "target outside the workspace, joint limits or force range";
    case Status::kObserverUnstable: return "observer gain too high for the cycle time";
    case Status::kInvalidSafetyLimit: return "safety limit out of range (guard would be off)";
  }
  return "unknown status";
}

// Bits of StatusFlags::bits, set by step() for the cycle that produced the output.
enum class Flag : std::uint32_t {
  kNotStarted = 1u << 0,          // step() before start(): output is zero torque
  kInputNonFinite = 1u << 1,      // NaN/Inf in q, qd, f_tip or dt: safe-hold output
  kInputOutOfRange = 1u << 2,     // |q| beyond limits + margin, |qd| > factor * qd_max,
                                  // |f_tip| > f_max or dt outside (0, dt_max]: safe-hold output
  kTorqueSaturated = 1u << 3,     // at least one joint clipped to +-tau_max (see saturated_joints)
  kJointLimit = 1u << 4,          // q outside [q_min + margin, q_max - margin] (monitoring)
  kVelocityLimit = 1u << 5,       // |qd| > qd_max (monitoring)
  kSingular = 1u << 6,            // damped least squares active on some level (Remark 4)
  kBasisSvd = 1u << 7,            // SVD null-space basis used on some level (Ott partition
                                  // ill-conditioned)
  kExternalTorqueHigh = 1u << 8,  // |tau_ext estimate| above the fallback limit this cycle
  kFallback = 1u << 9,            // section 5.4 joint impedance engaged (blend > 0)
  kForceIntegralClamped = 1u << 10,  // eq. 23 anti-windup clamp active
  kObserverCompensationOff = 1u << 11,  // configured "without observer" run
  kVelocityGlitch = 1u << 12,  // some joint's qd was implausible (sensing.hpp): replaced by the
                               // one-cycle prediction (StatusFlags::qd_glitch_joints)
  kVelocityInconsistent = 1u << 13,  // a joint's q or qd channel stayed implausible for
                                     // SensorModel::max_replaced_cycles: safe hold
  kStaleData = 1u << 14,     // some joint's q/qd or the tip force is not new this cycle
                             // (Input::joints_fresh, force_fresh; StatusFlags::stale_joints)
  kFaultLatched = 1u << 15,  // stale data lasted stale_fault_cycles: Mode::kFault until
                             // clear_fault()
  kContact = 1u << 16,       // collision.hpp: the contact class (between the two levels)
  kCollision = 1u << 17,     // collision.hpp: the collision class, or its latched reaction
  kPositionGlitch = 1u << 18,  // some joint's q was implausible (sensing.hpp): replaced by the
                               // prediction from the previous position (q_glitch_joints)
};

struct StatusFlags {
  std::uint32_t bits = 0;
  std::uint8_t saturated_joints = 0;  // bit j: joint j+1 clipped this cycle
  std::uint8_t limit_joints = 0;      // bit j: joint j+1 near/over its position limit
  std::uint8_t velocity_joints = 0;   // bit j: joint j+1 over its velocity limit
  std::uint8_t stale_joints = 0;      // bit j: joint j+1's data not new this cycle
  std::uint8_t q_glitch_joints = 0;   // bit j: joint j+1's q replaced this cycle
  std::uint8_t qd_glitch_joints = 0;  // bit j: joint j+1's qd replaced this cycle

  [[nodiscard]] constexpr bool has(Flag f) const noexcept {
    return (bits & static_cast<std::uint32_t>(f)) != 0;
  }
  constexpr void set(Flag f) noexcept { bits |= static_cast<std::uint32_t>(f); }
};

// What the torque of this cycle is made of.
enum class Mode : std::uint8_t {
  kNotStarted,
  kTasks,        // eq. 19 with all levels
  kToImpedance,  // blending from eq. 19 to joint impedance (fallback engaging)
  kImpedance,    // section 5.4: Z = I in eq. 26, main tasks suspended
  kToTasks,      // blending back from joint impedance to eq. 19
  kSafeHold,     // invalid input: gravity torque of the last valid q, clipped
  kHoldTorque,   // stale data for at most stale_hold_cycles: the previous torque again
  kFault,        // latched (stale data too long): safe-hold torque; the I/O layer quick-
                 // stops the drives; only clear_fault() leaves it
  kCollisionReaction,  // collision.hpp: reflex or stop, then hold; clear_collision() leaves it
};

}  // namespace lwrctl::firmware
