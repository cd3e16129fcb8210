#pragma once
// CiA 402-2 (drives and motion control, CANopen profile) objects used by the master,
// with their data types and units, and the torque scaling of 0x6071/0x6077; plus the
// two manufacturer-specific torque objects of the arm's drives (0x2071/0x2077).
#include <cmath>
#include <cstdint>

#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::cia402 {

namespace object {
inline constexpr std::uint16_t kControlword = 0x6040;        // UNSIGNED16 (§6.3.1)
inline constexpr std::uint16_t kStatusword = 0x6041;         // UNSIGNED16 (§6.3.2)
inline constexpr std::uint16_t kQuickStopOptionCode = 0x605A;// INTEGER16
inline constexpr std::uint16_t kModesOfOperation = 0x6060;   // INTEGER8
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;  // INTEGER8
inline constexpr std::uint16_t kPositionActual = 0x6064;     // INTEGER32, position units (increments)
inline constexpr std::uint16_t kVelocityActual = 0x606C;     // INTEGER32, velocity units (see below)
inline constexpr std::uint16_t kTargetTorque = 0x6071;       // INTEGER16, per mille of 0x6076
inline constexpr std::uint16_t kRatedTorque = 0x6076;        // UNSIGNED32, mN m
inline constexpr std::uint16_t kTorqueActual = 0x6077;       // INTEGER16, per mille of 0x6076
// Manufacturer-specific area (0x2000-0x5FFF, CiA 301 §7.4.1) of the arm's drives
// (docs/hal.md, "Drive object dictionary"): the torque as INTEGER32 in 0.1 mN m, so the
// step does not depend on the rated torque (0x6071 in per mille of 176 N m is 0.176 N m).
// Not 1 mN m: Case II's tool roll (joint 7) is held with less than 1.5 N m/rad (Lambda
// kp on its small inertia), so the +-0.5 mN m of rounding left it a dead band of 0.34 mrad
// (docs/results.md, "Through the CANopen bus"). Same semantics as 0x6071/0x6077
// otherwise; the indices mirror them.
inline constexpr std::uint16_t kTargetTorqueFine = 0x2071;  // INTEGER32, 0.1 mN m
inline constexpr std::uint16_t kTorqueActualFine = 0x2077;  // INTEGER32, 0.1 mN m
// Bit lengths for PDO mapping entries.
inline constexpr std::uint8_t kBits16 = 16;
inline constexpr std::uint8_t kBits32 = 32;
inline constexpr std::uint8_t kBits8 = 8;
}  // namespace object
// 0x606C velocity actual value: "velocity units" of the factor group (0x60A9 SI unit
// velocity, default increments per second on most drives); this layer passes the raw
// INTEGER32 through and the joint layer scales it with the drive's configured units.

// Modes of operation (0x6060 / 0x6061, CiA 402-2 §6.2.3 Table).
enum class Mode : std::int8_t {
  kNone = 0,
  kProfilePosition = 1,
  kVelocity = 2,
  kProfileVelocity = 3,
  kProfileTorque = 4,
  kHoming = 6,
  kInterpolatedPosition = 7,
  kCyclicSyncPosition = 8,
  kCyclicSyncVelocity = 9,
  kCyclicSyncTorque = 10,  // the mode this controller runs the joints in
};

// Torque (N m) -> 0x6071 target torque, per mille of the rated torque (0x6076, mN m):
//   per_mille = torque_nm * 1e6 / rated_mnm   (1 N m = 1000 mN m, 1 = 1000 per mille)
// Rounded to nearest. Non-finite torque -> 0 (no torque) and kNonFinite; beyond the
// INTEGER16 range -> saturated and kClamped; rated 0 -> 0 and kInvalidArgument.
[[nodiscard]] inline Status torque_to_per_mille(double torque_nm, std::uint32_t rated_mnm,
                                                std::int16_t& out) noexcept;
// 0x6077 torque actual (per mille) -> N m. Rated 0 gives 0. Inline: decoded for every
// joint in every cycle.
[[nodiscard]] inline double per_mille_to_torque(std::int16_t per_mille,
                                                std::uint32_t rated_mnm) noexcept {
  return static_cast<double>(per_mille) * static_cast<double>(rated_mnm) / (1000.0 * 1000.0);
}

// 0x2071 / 0x2077 count this many units per mN m (0.1 mN m each).
inline constexpr std::uint32_t kFineTorqueUnitsPerMnm = 10;
// Torque (N m) -> 0x2071 target torque, 0.1 mN m (INTEGER32): torque_nm * 10^4 rounded
// to nearest, halves away from zero. Non-finite -> 0 and kNonFinite; beyond the
// INTEGER32 range (+-214 748 N m) -> saturated and kClamped.
[[nodiscard]] inline Status torque_to_fine(double torque_nm, std::int32_t& out) noexcept;
// 0x2077 torque actual (0.1 mN m) -> N m (inline, as per_mille_to_torque).
[[nodiscard]] inline double fine_to_torque(std::int32_t fine) noexcept {
  return static_cast<double>(fine) / (1000.0 * static_cast<double>(kFineTorqueUnitsPerMnm));
}

// ---- Definitions (inline: every joint's torque is encoded in every cycle) ----
namespace detail {
inline constexpr double kPerMillePerUnit = 1000.0;  // 1.0 of rated torque = 1000 per mille
inline constexpr double kMnmPerNm = 1000.0;
inline constexpr double kFinePerNm =
    kMnmPerNm * kFineTorqueUnitsPerMnm;  // 0x2071 / 0x2077 units per N m
// std::lround's result (nearest, halves away from zero) for -2^31 - 1/2 < x < 2^31 - 1/2
// (what the callers' saturation leaves), without a library call: the truncation t fits
// INTEGER32 there and x - t is exact (|x - t| < 1, no bits lost), so the comparisons
// with 1/2 decide exactly as lround does.
[[nodiscard]] inline std::int32_t round_half_away(double x) noexcept {
  const auto t = static_cast<std::int32_t>(x);
  const double f = x - static_cast<double>(t);
  if (f >= 0.5) return t + 1;
  if (f <= -0.5) return t - 1;
  return t;
}
}  // namespace detail

inline Status torque_to_per_mille(double torque_nm, std::uint32_t rated_mnm,
                                  std::int16_t& out) noexcept {
  out = 0;
  if (rated_mnm == 0) return Status::kInvalidArgument;
  if (!std::isfinite(torque_nm)) return Status::kNonFinite;  // no torque: the defined safe value
  const double pm =
      torque_nm * detail::kMnmPerNm * detail::kPerMillePerUnit / static_cast<double>(rated_mnm);
  // Saturate only what would not round into INTEGER16 (so -32768.0000001 from the
  // floating-point round trip is not reported as clamped).
  if (pm >= 32767.0 + 0.5) {
    out = INT16_MAX;
    return Status::kClamped;
  }
  if (pm <= -32768.0 - 0.5) {
    out = INT16_MIN;
    return Status::kClamped;
  }
  out = static_cast<std::int16_t>(detail::round_half_away(pm));
  return Status::kOk;
}

inline Status torque_to_fine(double torque_nm, std::int32_t& out) noexcept {
  out = 0;
  if (!std::isfinite(torque_nm)) return Status::kNonFinite;  // no torque: the defined safe value
  const double units = torque_nm * detail::kFinePerNm;
  // As above: saturate only what would not round into INTEGER32. Both bounds are exact
  // in a double, and inside them the rounded value fits INTEGER32.
  if (units >= 2147483647.0 + 0.5) {
    out = INT32_MAX;
    return Status::kClamped;
  }
  if (units <= -2147483648.0 - 0.5) {
    out = INT32_MIN;
    return Status::kClamped;
  }
  out = detail::round_half_away(units);
  return Status::kOk;
}

}  // namespace lwrctl::hal::cia402
