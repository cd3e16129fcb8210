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
#include <cstddef>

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
  // compilers turn ternaries into branches on the state. n is formed in floating point too,
  // exactly (k is an integer below 2^51): m = floor(k / 4) = round(k / 4 - 3/8) (k / 4 - 3/8
  // is never half-way between integers), n = k - 4 m, h = floor(n / 2) = round(n / 2 - 1/4)
  // and the parity w = n - 2 h. No float-to-integer conversion (undefined behaviour for a
  // NaN input) and no integer lanes, so a loop over several angles vectorizes (sincos_n()).
  const double m = (k * 0.25 - 0.375 + kRound) - kRound;
  const double n = k - 4.0 * m;
  const double h = (n * 0.5 - 0.25 + kRound) - kRound;
  const double w = n - 2.0 * h;
  const double s0 = w * cr + (1.0 - w) * sr;
  const double c0 = w * sr + (1.0 - w) * cr;
  // sin changes sign in quadrants 2 and 3 (h = 1), cos in quadrants 1 and 2 (w xor h).
  const double sign_s = 1.0 - 2.0 * h;
  const double sign_c = 1.0 - 2.0 * (w + h - 2.0 * w * h);
  return {sign_s * s0, sign_c * c0};
}

// sincos() of N angles, lane by lane the same arithmetic (so the same results): a loop of
// straight-line floating-point code over arrays, which the compiler vectorizes (two lanes on
// the x86-64 baseline's SSE2; the 7 joint angles of a cycle are about half the instructions of
// seven scalar calls).
template <std::size_t N>
inline void sincos_n(const double (&x)[N], double (&s)[N], double (&c)[N]) noexcept {
  for (std::size_t i = 0; i < N; ++i) {
    const SinCos sc = sincos(x[i]);
    s[i] = sc.s;
    c[i] = sc.c;
  }
}

}  // namespace lwrctl::model
