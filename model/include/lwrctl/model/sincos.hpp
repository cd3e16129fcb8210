#pragma once
// Branch-free sin and cos of one angle, for the 7 joint angles of every cycle. libm's sin/cos
// (glibc: ~190 instructions each here; newlib on the Cortex-M7: far more) are the largest
// single item of a model cycle after the generated code itself.
//
// Method: x = k pi/2 + r with k = round(x 2/pi) and |r| <= pi/4 (Cody-Waite: pi/2 split in
// three parts whose first two have 32 significant bits, so k * part is exact for |k| < 2^21),
// Taylor polynomials of sin and cos on |r| <= pi/4 (truncation < 1e-19), and the quadrant's
// swap/sign picked by selects. Accurate to a few 1e-16 for |x| < 1e6 rad (tested against
// std::sin/std::cos); for larger |x| the reduction loses accuracy, irrelevant for joint angles.
#include <bit>
#include <cstdint>

namespace lwrctl::model {

struct SinCos {
  double s, c;
};

[[nodiscard]] inline SinCos sincos(double x) noexcept {
  constexpr double kTwoOverPi = 0.6366197723675814;
  constexpr double kPio2Hi = 1.5707963267341256;      // pi/2, leading 32 bits
  constexpr double kPio2Mid = 6.077100506303966e-11;  // next 32 bits
  constexpr double kPio2Lo = 2.0222662487959506e-21;  // remainder
  // Round to nearest integer without libm: adding 1.5 * 2^52 pushes the fraction out of the
  // mantissa (default rounding mode; the project never compiles with -ffast-math).
  constexpr double kRound = 6755399441055744.0;
  const double t = x * kTwoOverPi + kRound;
  const double k = t - kRound;
  const double r = ((x - k * kPio2Hi) - k * kPio2Mid) - k * kPio2Lo;
  const double r2 = r * r;
  // sin r = r - r^3/3! + ... + r^17/17!, cos r = 1 - r^2/2! + ... + r^16/16! (Horner in r^2).
  const double ps =
      -0.16666666666666666 +
      r2 * (0.008333333333333333 +
            r2 * (-0.0001984126984126984 +
                  r2 * (2.7557319223985893e-06 +
                        r2 * (-2.505210838544172e-08 +
                              r2 * (1.6059043836821613e-10 +
                                    r2 * (-7.647163731819816e-13 + r2 * 2.8114572543455206e-15))))));
  const double pc =
      0.041666666666666664 +
      r2 * (-0.001388888888888889 +
            r2 * (2.48015873015873e-05 +
                  r2 * (-2.755731922398589e-07 +
                        r2 * (2.08767569878681e-09 +
                              r2 * (-1.1470745597729725e-11 + r2 * (4.779477332387385e-14))))));
  const double sr = r + r * r2 * ps;
  const double cr = (1.0 - 0.5 * r2) + r2 * r2 * pc;
  // Quadrant n = k mod 4: (sin, cos) = (sr, cr), (cr, -sr), (-sr, -cr), (-cr, sr). The
  // selection is arithmetic (weights exactly 0/1, signs exactly +-1, so it is exact) because
  // compilers turn ternaries into branches on the state.
  // n comes from the low mantissa bits of t (= k mod 4, also for negative k): no
  // float-to-integer conversion, which would be undefined behaviour for a NaN input.
  const auto n = static_cast<std::uint32_t>(std::bit_cast<std::uint64_t>(t) & 3u);
  const double w = static_cast<double>(n & 1u);
  const double s0 = w * cr + (1.0 - w) * sr;
  const double c0 = w * sr + (1.0 - w) * cr;
  const double sign_s = 1.0 - 2.0 * static_cast<double>((n >> 1u) & 1u);
  const double sign_c = 1.0 - 2.0 * static_cast<double>(((n + 1u) >> 1u) & 1u);
  return {sign_s * s0, sign_c * c0};
}

}  // namespace lwrctl::model
