// C++ side of the Python binding tests (python/tests): the same computations the bindings
// run, printed as hexadecimal floats so that the tests compare them bit for bit.
//   lwrctl_py_reference model < states   (lines: 21 numbers q, qd, qdd)  -> per state:
//       FK (8 frames x 12), J tool, Jdot qd tool, M, C, g, inverse dynamics
//   lwrctl_py_reference case2 N          -> N lines: tau (7) then q (7) after the cycle
// The Case II loop: default_config<CaseII>(), start at q_d + a fixed offset, and a plant
// that is the model itself, qdd = M^-1 (tau - C qd - g) by the explicit Cholesky below
// and semi-implicit Euler at dt = 1 ms; python/tests/test_controller.py writes the same
// plant in plain Python floats (scalar IEEE operations in the same order).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/firmware/paper_cases.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace {

using lwrctl::model::Mat67;
using lwrctl::model::Mat7;
using lwrctl::model::Vec3;
using lwrctl::model::Vec6;
using lwrctl::model::Vec7;

void print_values(const double* v, int n) {
  for (int i = 0; i < n; ++i) std::printf("%s%a", i ? " " : "", v[i]);
  std::printf("\n");
}

template <int R, int C>
void print_matrix(const Eigen::Matrix<double, R, C>& m) {
  double v[static_cast<std::size_t>(R * C)];
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < C; ++j) v[i * C + j] = m(i, j);
  print_values(v, R * C);
}

int model_states() {
  const auto params = lwrctl::model::nominal_params();
  lwrctl::model::Workspace ws{};
  double x[21];
  while (true) {
    for (double& xi : x)
      if (std::scanf("%lf", &xi) != 1) return 0;
    Vec7 q, qd, qdd, tau;
    for (int i = 0; i < 7; ++i) {
      q(i) = x[i];
      qd(i) = x[7 + i];
      qdd(i) = x[14 + i];
    }
    lwrctl::model::update_kinematics(params, ws, q);
    double fk[8 * 12];
    for (std::size_t k = 0; k < 8; ++k)
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
          fk[12 * k + static_cast<std::size_t>(4 * i + j)] = ws.frame[k].R(i, j);
        fk[12 * k + static_cast<std::size_t>(4 * i + 3)] = ws.frame[k].p(i);
      }
    print_values(fk, 96);
    Mat67 J;
    lwrctl::model::point_jacobian(ws, lwrctl::model::Frame::kTool, Vec3::Zero(), J);
    print_matrix(J);
    lwrctl::model::update_dynamics(params, ws, q, qd);
    Vec6 b;
    lwrctl::model::point_jacobian_dot_qd(ws, lwrctl::model::Frame::kTool, Vec3::Zero(), b);
    print_matrix(b);
    print_matrix(ws.M);
    print_matrix(ws.C);
    print_matrix(ws.g);
    lwrctl::model::inverse_dynamics(params, ws, q, qd, qdd, tau);
    print_matrix(tau);
  }
}

// x = M^-1 y by an explicit Cholesky (row by row), the order the Python test repeats.
void solve_spd(const Mat7& M, const double* y, double* x) {
  double L[7][7] = {};
  for (int i = 0; i < 7; ++i)
    for (int j = 0; j <= i; ++j) {
      double s = M(i, j);
      for (int k = 0; k < j; ++k) s = s - L[i][k] * L[j][k];
      L[i][j] = i == j ? std::sqrt(s) : s / L[j][j];
    }
  double z[7];
  for (int i = 0; i < 7; ++i) {
    double s = y[i];
    for (int k = 0; k < i; ++k) s = s - L[i][k] * z[k];
    z[i] = s / L[i][i];
  }
  for (int i = 6; i >= 0; --i) {
    double s = z[i];
    for (int k = i + 1; k < 7; ++k) s = s - L[k][i] * x[k];
    x[i] = s / L[i][i];
  }
}

int case2(int cycles) {
  using namespace lwrctl::firmware;
  const auto params = lwrctl::model::nominal_params();
  Controller<CaseII> ctrl(params);
  const Config<CaseII> cfg = default_config<CaseII>();
  if (ctrl.configure(cfg) != Status::kOk) return 2;
  const double offset[7] = {0.02, -0.03, 0.01, 0.02, -0.02, 0.03, 0.01};
  Vec7 q = cfg.null_space.q_d, qd = Vec7::Zero();
  for (int i = 0; i < 7; ++i) q(i) = q(i) + offset[i];
  if (ctrl.start(q, qd, Vec3::Zero()) != Status::kOk) return 3;
  lwrctl::model::Workspace ws{};
  const double dt = 1e-3;
  for (int k = 0; k < cycles; ++k) {
    Input in;
    in.q = q;
    in.qd = qd;
    in.dt = dt;
    const Vec7 tau = ctrl.step(in).tau;
    lwrctl::model::update_dynamics(params, ws, q, qd);
    double y[7], qdd[7];
    for (int i = 0; i < 7; ++i) {
      double cqd = 0.0;
      for (int j = 0; j < 7; ++j) cqd = cqd + ws.C(i, j) * qd(j);
      y[i] = tau(i) - cqd - ws.g(i);
    }
    solve_spd(ws.M, y, qdd);
    for (int i = 0; i < 7; ++i) {
      qd(i) = qd(i) + dt * qdd[i];
      q(i) = q(i) + dt * qd(i);
    }
    double row[14];
    for (int i = 0; i < 7; ++i) {
      row[i] = tau(i);
      row[7 + i] = q(i);
    }
    print_values(row, 14);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::strcmp(argv[1], "model") == 0) return model_states();
  if (argc >= 3 && std::strcmp(argv[1], "case2") == 0) return case2(std::stoi(argv[2]));
  std::fprintf(stderr, "usage: lwrctl_py_reference model < states | case2 N\n");
  return 2;
}
