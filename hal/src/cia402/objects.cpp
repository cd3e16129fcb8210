#include "lwrctl/hal/cia402/objects.hpp"

#include <cmath>

namespace lwrctl::hal::cia402 {

namespace {
constexpr double kPerMillePerUnit = 1000.0;  // 1.0 of rated torque = 1000 per mille
constexpr double kMnmPerNm = 1000.0;
constexpr double kMax = 32767.0;
constexpr double kMin = -32768.0;
constexpr double kMaxI32 = 2147483647.0;
constexpr double kMinI32 = -2147483648.0;
constexpr double kFinePerNm = kMnmPerNm * kFineTorqueUnitsPerMnm;  // 0x2071 / 0x2077 units per N m
// (per_mille_to_torque and fine_to_torque, inline in objects.hpp, use the same constants.)
static_assert(kMnmPerNm * kPerMillePerUnit == 1000.0 * 1000.0 && kFinePerNm == 10000.0);

// std::lround's result (nearest, halves away from zero) for -2^31 - 1/2 < x < 2^31 - 1/2
// (what the callers' saturation leaves), inline rather than a library call per joint and
// cycle: the truncation t fits INTEGER32 there and x - t is exact (|x - t| < 1, no bits
// lost), so the comparisons with 1/2 decide exactly as lround does.
std::int32_t round_half_away(double x) noexcept {
  const auto t = static_cast<std::int32_t>(x);
  const double f = x - static_cast<double>(t);
  if (f >= 0.5) return t + 1;
  if (f <= -0.5) return t - 1;
  return t;
}
}  // namespace

Status torque_to_per_mille(double torque_nm, std::uint32_t rated_mnm, std::int16_t& out) noexcept {
  out = 0;
  if (rated_mnm == 0) return Status::kInvalidArgument;
  if (!std::isfinite(torque_nm)) return Status::kNonFinite;  // no torque: the defined safe value
  const double pm = torque_nm * kMnmPerNm * kPerMillePerUnit / static_cast<double>(rated_mnm);
  // Saturate only what would not round into INTEGER16 (so -32768.0000001 from the
  // floating-point round trip is not reported as clamped).
  if (pm >= kMax + 0.5) {
    out = INT16_MAX;
    return Status::kClamped;
  }
  if (pm <= kMin - 0.5) {
    out = INT16_MIN;
    return Status::kClamped;
  }
  out = static_cast<std::int16_t>(round_half_away(pm));
  return Status::kOk;
}


Status torque_to_fine(double torque_nm, std::int32_t& out) noexcept {
  out = 0;
  if (!std::isfinite(torque_nm)) return Status::kNonFinite;  // no torque: the defined safe value
  const double units = torque_nm * kFinePerNm;
  // As above: saturate only what would not round into INTEGER32. Both bounds are exact
  // in a double, and inside them the rounded value fits INTEGER32.
  if (units >= kMaxI32 + 0.5) {
    out = INT32_MAX;
    return Status::kClamped;
  }
  if (units <= kMinI32 - 0.5) {
    out = INT32_MIN;
    return Status::kClamped;
  }
  out = round_half_away(units);
  return Status::kOk;
}


}  // namespace lwrctl::hal::cia402
