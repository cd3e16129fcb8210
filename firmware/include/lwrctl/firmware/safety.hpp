#pragma once
// Safety layer: input guard, joint monitoring, torque saturation and the
// section 5.4 fallback state machine (joint impedance with hysteresis and blends).
#include <cmath>
#include <cstdint>

#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/status.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::firmware {

// Returns Flag bits kInputNonFinite / kInputOutOfRange (0 = usable input).
[[nodiscard]] inline std::uint32_t check_input(const model::Params& p, const SafetyConfig& s,
                                               const Vec7& q, const Vec7& qd, const Vec3& f,
                                               double dt) noexcept {
  const bool finite = q.allFinite() && qd.allFinite() && f.allFinite() && std::isfinite(dt);
  if (!finite) return static_cast<std::uint32_t>(Flag::kInputNonFinite);
  bool ok = dt > 0.0 && dt <= s.dt_max && f.norm() <= s.f_max;
  for (int j = 0; j < 7; ++j) {
    ok = ok && q(j) >= p.q_min(j) - s.q_invalid_margin && q(j) <= p.q_max(j) + s.q_invalid_margin;
    ok = ok && std::abs(qd(j)) <= s.qd_invalid_factor * p.qd_max(j);
  }
  return ok ? 0u : static_cast<std::uint32_t>(Flag::kInputOutOfRange);
}

// True if every joint velocity is finite and within the guard (qd_invalid_factor * qd_max).
[[nodiscard]] inline bool velocity_in_guard(const model::Params& p, const SafetyConfig& s,
                                            const Vec7& qd) noexcept {
  if (!qd.allFinite()) return false;
  for (int j = 0; j < 7; ++j)
    if (std::abs(qd(j)) > s.qd_invalid_factor * p.qd_max(j)) return false;
  return true;
}

// True if every joint position is finite and within the limits by q_invalid_margin.
[[nodiscard]] inline bool position_in_guard(const model::Params& p, const SafetyConfig& s,
                                            const Vec7& q) noexcept {
  if (!q.allFinite()) return false;
  for (int j = 0; j < 7; ++j)
    if (q(j) < p.q_min(j) - s.q_invalid_margin || q(j) > p.q_max(j) + s.q_invalid_margin)
      return false;
  return true;
}

// Position / velocity monitoring: sets kJointLimit / kVelocityLimit and the joint masks.
inline void monitor_joints(const model::Params& p, const SafetyConfig& s, const Vec7& q,
                           const Vec7& qd, StatusFlags& st) noexcept {
  for (int j = 0; j < 7; ++j) {
    const auto bit = static_cast<std::uint8_t>(1u << j);
    if (q(j) < p.q_min(j) + s.joint_limit_margin || q(j) > p.q_max(j) - s.joint_limit_margin) {
      st.limit_joints = static_cast<std::uint8_t>(st.limit_joints | bit);
      st.set(Flag::kJointLimit);
    }
    if (std::abs(qd(j)) > p.qd_max(j)) {
      st.velocity_joints = static_cast<std::uint8_t>(st.velocity_joints | bit);
      st.set(Flag::kVelocityLimit);
    }
  }
}

// Clips every joint to +-scale*tau_max; a non-finite command becomes 0 for that joint.
// Returns the mask of clipped joints.
[[nodiscard]] inline std::uint8_t saturate_torque(const Vec7& tau_max, double scale,
                                                  const Vec7& in, Vec7& out) noexcept {
  std::uint8_t mask = 0;
  for (int j = 0; j < 7; ++j) {
    const double lim = scale * tau_max(j);
    double v = in(j);
    if (!std::isfinite(v)) {
      v = 0.0;
      mask = static_cast<std::uint8_t>(mask | (1u << j));
    } else if (v > lim) {
      v = lim;
      mask = static_cast<std::uint8_t>(mask | (1u << j));
    } else if (v < -lim) {
      v = -lim;
      mask = static_cast<std::uint8_t>(mask | (1u << j));
    }
    out(j) = v;
  }
  return mask;
}

// Section 5.4 fallback. ratio = max_j |tau_ext,j| / tau_ext_limit_j.
//  - ratio > 1: engage (latch the anchor configuration), blend -> 1 in blend_in_time.
//  - engaged and ratio < exit_fraction continuously for hold_time: release, blend -> 0
//    in blend_out_time (a ratio > 1 while blending out engages again).
// The blend weight uses a smoothstep of the linear ramp so the torque is C1 in time.
struct FallbackState {
  bool engaged = false;
  double ramp = 0.0;        // linear 0..1
  double blend = 0.0;       // smoothstep(ramp): weight of the impedance torque
  double quiet_time = 0.0;  // time with ratio < exit_fraction while engaged
  Vec7 q_anchor = Vec7::Zero();
};

inline void fallback_reset(FallbackState& f) noexcept { f = FallbackState{}; }

// Returns true if the estimate exceeded the limit this cycle.
inline bool fallback_update(const FallbackConfig& c, FallbackState& f, const Vec7& tau_ext,
                            const Vec7& q, double dt) noexcept {
  if (!c.enabled) {
    fallback_reset(f);
    return false;
  }
  double ratio = 0.0;
  for (int j = 0; j < 7; ++j) {
    const double rj = std::abs(tau_ext(j)) / c.tau_ext_limit(j);
    ratio = rj > ratio ? rj : ratio;
  }
  const bool high = ratio > 1.0;
  if (high) {
    if (!f.engaged && f.ramp <= 0.0) f.q_anchor = q;  // fresh engagement: hold here
    f.engaged = true;
    f.quiet_time = 0.0;
  } else if (f.engaged) {
    f.quiet_time = ratio < c.exit_fraction ? f.quiet_time + dt : 0.0;
    if (f.quiet_time >= c.hold_time) f.engaged = false;
  }
  if (f.engaged) {
    f.ramp = c.blend_in_time > 0.0 ? f.ramp + dt / c.blend_in_time : 1.0;
  } else {
    f.ramp = c.blend_out_time > 0.0 ? f.ramp - dt / c.blend_out_time : 0.0;
  }
  f.ramp = f.ramp < 0.0 ? 0.0 : (f.ramp > 1.0 ? 1.0 : f.ramp);
  f.blend = f.ramp * f.ramp * (3.0 - 2.0 * f.ramp);
  return high;
}

}  // namespace lwrctl::firmware
