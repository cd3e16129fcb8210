#pragma once
// A forward-mode dual number (value, derivative along one direction) and the generated state
// type (gen::State of model/gen/lwr4_gen.hpp) holding them in minimal owning containers.
// Instantiating the generated templates with it gives exact time derivatives (dM/dt, dJ/dt
// along qd): the scalar and container parameters of the generated code at work. Needs the
// lwrctl_model_gen target.
#include <array>
#include <cstddef>

#include "lwr4_gen.hpp"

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
// Container policy of gen::State: owning, DH frames 1..7 only (the tool frame is the facade's).
struct DualContainers {
  using Vec7 = DArr<7, 1>;
  using Mat7 = DArr<7, 7>;
  using Frames = std::array<DualPose, 7>;
  using Vec3s = std::array<DArr<3, 1>, 7>;
};
using DualWorkspace = model::gen::State<Dual, DualContainers>;

}  // namespace lwrctl::test
