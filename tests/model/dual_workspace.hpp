#pragma once
// A forward-mode dual number (value, derivative along one direction) and a workspace of
// them with the Eigen-style accessors the generated templates use. Instantiating
// model/gen/lwr4_gen.hpp with it gives exact time derivatives (dM/dt, dJ/dt along qd):
// the template Scalar parameter of the generated code at work.
#include <array>
#include <cstddef>

namespace lwrctl::test {

struct Dual {
  double v = 0.0, d = 0.0;
  Dual() = default;
  explicit Dual(double x) : v(x) {}
  Dual(double x, double dx) : v(x), d(dx) {}
};
inline Dual operator+(Dual a, Dual b) { return {a.v + b.v, a.d + b.d}; }
inline Dual operator-(Dual a, Dual b) { return {a.v - b.v, a.d - b.d}; }
inline Dual operator-(Dual a) { return {-a.v, -a.d}; }
inline Dual operator*(Dual a, Dual b) { return {a.v * b.v, a.d * b.v + a.v * b.d}; }

// Minimal column-major containers with the Eigen-style accessors the generated code uses.
template <int R, int C>
struct DArr {
  std::array<Dual, static_cast<std::size_t>(R * C)> a{};
  Dual& operator()(int i) { return a[static_cast<std::size_t>(i)]; }
  const Dual& operator()(int i) const { return a[static_cast<std::size_t>(i)]; }
  Dual& operator()(int r, int c) { return a[static_cast<std::size_t>(r + R * c)]; }
  const Dual& operator()(int r, int c) const { return a[static_cast<std::size_t>(r + R * c)]; }
};
struct DualPose {
  DArr<3, 3> R;
  DArr<3, 1> p;
};
struct DualWorkspace {
  DArr<7, 1> sin_q, cos_q, qd;
  std::array<DualPose, 8> frame;
  std::array<DArr<3, 1>, 7> omega, vel, alpha_bias, acc_bias;
  DArr<7, 7> M, C;
  DArr<7, 1> g;
};

}  // namespace lwrctl::test
