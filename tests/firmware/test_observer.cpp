// The momentum observer (eq. 21) in both discretizations on the model plant: the
// response of r to a step in tau_ext is first order with the discrete pole of the
// discretization (within 2%) and close to 1/K_obs (within 5%).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <ostream>

#include "lwrctl/firmware/controller.hpp"
#include "model_plant.hpp"

namespace lwrctl::firmware {
namespace {

using test::Plant;
constexpr double kDt = 1e-3;

// Discrete time constant of the observer's pole.
double discrete_time_constant(ObserverDiscretization d, double K, double dt) {
  const double z = d == ObserverDiscretization::kEuler ? 1.0 - K * dt
                                                       : (1.0 - 0.5 * K * dt) / (1.0 + 0.5 * K * dt);
  return -dt / std::log(z);
}

// The full controller (Case III, observer compensation on) on the model plant, a
// 20 N push on link 3 stepping on at t = 50 ms. Returns the time constant of
// e = r + tau_ext on the most excited joint, from a least-squares fit of log|e|
// between 80% and 2% of its initial value.
double measured_time_constant(ObserverDiscretization d, double K, ObserverTorqueTiming timing) {
  Plant plant;
  Controller<CaseIII> ctrl(model::nominal_params());
  auto cfg = default_config<CaseIII>();
  cfg.observer.gain = Vec7::Constant(K);
  cfg.observer.discretization = d;
  cfg.observer.torque_timing = timing;
  plant.q = cfg.null_space.q_d;
  EXPECT_EQ(ctrl.configure(cfg), Status::kOk);
  EXPECT_EQ(ctrl.start(plant.q, plant.qd, Vec3::Zero()), Status::kOk);
  const Vec7 tau_ext = plant.push_torque(model::Frame::kLink3, Vec3(0.0, 20.0, 0.0));
  int jmax = 0;
  tau_ext.cwiseAbs().maxCoeff(&jmax);
  const int k_step = 50;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (int k = 0; k < 400; ++k) {
    // The push acts from t_k on; the observer sees it from the next measurement.
    plant.tau_ext = k >= k_step ? tau_ext : Vec7::Zero();
    Input in;
    in.q = plant.q;
    in.qd = plant.qd;
    in.dt = kDt;
    const auto& out = ctrl.step(in);
    if (k > k_step) {
      const double rel = (out.residual(jmax) + tau_ext(jmax)) / tau_ext(jmax);
      if (rel < 0.8 && rel > 0.02) {
        const double t = (k - k_step) * kDt;
        const double y = std::log(rel);
        sx += t;
        sy += y;
        sxx += t * t;
        sxy += t * y;
        ++n;
      }
    }
    plant.step(out.tau, kDt);
  }
  EXPECT_GT(n, 10);
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  return -1.0 / slope;
}

struct Case {
  ObserverDiscretization d;
  double K;
};
// The parameter's name in the test listing (ctest: .../FirstOrderWithDiscretePole/Euler_K50);
// GoogleTest would print the struct's bytes, padding included.
void PrintTo(const Case& c, std::ostream* os) {
  *os << (c.d == ObserverDiscretization::kEuler ? "Euler" : "Trapezoid") << "_K" << c.K;
}

class ObserverStep : public ::testing::TestWithParam<Case> {};

TEST_P(ObserverStep, FirstOrderWithDiscretePole) {
  const auto [d, K] = GetParam();
  const double tau_meas = measured_time_constant(d, K, ObserverTorqueTiming::kHeld);
  const double tau_pole = discrete_time_constant(d, K, kDt);
  std::printf("%s K_obs = %.0f: measured %.4f ms, discrete pole %.4f ms, 1/K %.4f ms\n",
              d == ObserverDiscretization::kEuler ? "Euler" : "trapezoid", K, 1e3 * tau_meas,
              1e3 * tau_pole, 1e3 / K);
  EXPECT_NEAR(tau_meas / tau_pole, 1.0, 0.02);
  EXPECT_NEAR(tau_meas * K, 1.0, 0.05);
  // For the record: Algorithm 1's literal torque timing couples the residual to the
  // reacting controller (docs/controller.md); it must still converge to -tau_ext.
  const double tau_alg1 = measured_time_constant(d, K, ObserverTorqueTiming::kAlgorithm1);
  std::printf("  with Algorithm 1's literal torque timing: %.4f ms (%.1f%% off the pole)\n",
              1e3 * tau_alg1, 100.0 * (tau_alg1 / tau_pole - 1.0));
  EXPECT_GT(tau_alg1, 0.0);
}

INSTANTIATE_TEST_SUITE_P(Discretizations, ObserverStep,
                         ::testing::Values(Case{ObserverDiscretization::kEuler, 50.0},
                                           Case{ObserverDiscretization::kTrapezoid, 50.0},
                                           Case{ObserverDiscretization::kTrapezoid, 100.0}));

// The recursions satisfy their definitions: Euler I_k = I_{k-1} + (tau + b_k + r_{k-1}) dt;
// trapezoid I_k = I_{k-1} + (tau + (b_k + b_{k-1})/2 + (r_k + r_{k-1})/2) dt; both with
// r_k = K (p_k - I_k), and p(0) = M qd0, r(0) = 0.
TEST(Observer, RecursionsMatchTheirDefinitions) {
  ObserverConfig cfg;
  cfg.gain << 10, 20, 30, 40, 50, 60, 70;
  const Vec7 qd0 = Vec7::LinSpaced(0.1, 0.7);
  Mat7 M = Mat7::Identity() + 0.1 * Mat7::Ones();
  const double dt = 1e-3;
  for (const auto d : {ObserverDiscretization::kEuler, ObserverDiscretization::kTrapezoid}) {
    cfg.discretization = d;
    MomentumObserver o;
    observer_start(o, M, qd0);
    EXPECT_LT((o.integral - M * qd0).norm(), 1e-15);
    EXPECT_EQ(o.r.norm(), 0.0);
    Vec7 I_prev = o.integral, r_prev = o.r, b_prev = Vec7::Zero();
    for (int k = 1; k < 20; ++k) {
      const Vec7 p = M * qd0 * std::cos(0.1 * k);
      const Vec7 tau = Vec7::Constant(std::sin(0.3 * k));
      const Vec7 b = Vec7::Constant(std::cos(0.7 * k));
      observer_update(cfg, o, p, tau, b, dt);
      EXPECT_LT((o.r - cfg.gain.cwiseProduct(p - o.integral)).norm(), 1e-12);
      if (d == ObserverDiscretization::kEuler) {
        EXPECT_LT((o.integral - (I_prev + (tau + b + r_prev) * dt)).norm(), 1e-12);
      } else {
        const Vec7 bp = k == 1 ? b : b_prev;
        EXPECT_LT((o.integral - (I_prev + (tau + 0.5 * (b + bp) + 0.5 * (o.r + r_prev)) * dt)).norm(),
                  1e-12);
      }
      I_prev = o.integral;
      r_prev = o.r;
      b_prev = b;
    }
  }
}

}  // namespace
}  // namespace lwrctl::firmware
