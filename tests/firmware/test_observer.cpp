// The momentum observer (eq. 21) in both discretizations on the model plant: the
// response of r to a step in tau_ext is first order with the discrete pole of the
// discretization (within 2%) and close to 1/K_obs (within 5%).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lwrctl/firmware/observer.hpp"
#include "plant.hpp"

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

// Arm held by a joint PD about q0 plus gravity compensation (a torque that does not
// depend on r), a 20 N push on link 3 stepping on at t = 50 ms. Returns the time
// constant of e = r + tau_ext on the most excited joint, from a least-squares fit of
// log|e| between 80% and 2% of its initial value.
double measured_time_constant(ObserverDiscretization d, double K) {
  Plant plant;
  plant.q << 0, M_PI / 6, 0, -M_PI / 2, 0, M_PI / 3, 0;
  const Vec7 q0 = plant.q;
  const Vec7 tau_ext = plant.push_torque(model::Frame::kLink3, Vec3(0.0, 20.0, 0.0));
  ObserverConfig cfg;
  cfg.gain = Vec7::Constant(K);
  cfg.discretization = d;
  MomentumObserver obs;
  model::update_dynamics(plant.params, plant.ws, plant.q, plant.qd);
  observer_start(obs, plant.ws.M, plant.qd);
  int jmax = 0;
  tau_ext.cwiseAbs().maxCoeff(&jmax);
  const Vec7 kp = Vec7::Constant(200.0), kd = Vec7::Constant(5.0);
  const int k_step = 50;
  double e0 = 0.0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (int k = 0; k < 400; ++k) {
    plant.tau_ext = k >= k_step ? tau_ext : Vec7::Zero();
    model::update_dynamics(plant.params, plant.ws, plant.q, plant.qd);
    const Vec7 tau = plant.ws.g + kp.cwiseProduct(q0 - plant.q) - kd.cwiseProduct(plant.qd);
    const Vec7 w = tau + plant.ws.C.transpose() * plant.qd - plant.ws.g;
    observer_update(cfg, obs, plant.ws.M * plant.qd, w, kDt);
    if (k == k_step) e0 = tau_ext(jmax);  // r was ~0 before the step
    if (k >= k_step) {
      const double e = obs.r(jmax) + tau_ext(jmax);
      const double rel = e / e0;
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
    plant.step(tau, kDt);
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  return -1.0 / slope;
}

struct Case {
  ObserverDiscretization d;
  double K;
};

class ObserverStep : public ::testing::TestWithParam<Case> {};

TEST_P(ObserverStep, FirstOrderWithDiscretePole) {
  const auto [d, K] = GetParam();
  const double tau_meas = measured_time_constant(d, K);
  const double tau_pole = discrete_time_constant(d, K, kDt);
  std::printf("%s K_obs = %.0f: measured %.4f ms, discrete pole %.4f ms, 1/K %.4f ms\n",
              d == ObserverDiscretization::kEuler ? "Euler" : "trapezoid", K, 1e3 * tau_meas,
              1e3 * tau_pole, 1e3 / K);
  EXPECT_NEAR(tau_meas / tau_pole, 1.0, 0.02);
  EXPECT_NEAR(tau_meas * K, 1.0, 0.05);
}

INSTANTIATE_TEST_SUITE_P(Discretizations, ObserverStep,
                         ::testing::Values(Case{ObserverDiscretization::kEuler, 50.0},
                                           Case{ObserverDiscretization::kTrapezoid, 50.0},
                                           Case{ObserverDiscretization::kTrapezoid, 100.0}));

// Algorithm 1 exactly: r_k = K (p_k - I_k), I_k = I_{k-1} + (w_k + r_{k-1}) dt; and the
// trapezoid satisfies its implicit definition r_k = K (p_k - I_k) with
// I_k = I_{k-1} + (w_k + r_k + w_{k-1} + r_{k-1}) dt / 2.
TEST(Observer, RecursionsMatchTheirDefinitions) {
  ObserverConfig cfg;
  cfg.gain << 10, 20, 30, 40, 50, 60, 70;
  Vec7 p0 = Vec7::LinSpaced(0.1, 0.7);
  Mat7 M = Mat7::Identity();
  for (const auto d : {ObserverDiscretization::kEuler, ObserverDiscretization::kTrapezoid}) {
    cfg.discretization = d;
    MomentumObserver o;
    observer_start(o, M, p0);
    EXPECT_LT((o.integral - p0).norm(), 1e-15);  // p(0) = M qd0, r(0) = 0
    Vec7 I_prev = o.integral, r_prev = o.r, w_prev = Vec7::Zero();
    for (int k = 1; k < 20; ++k) {
      const Vec7 p = p0 * std::cos(0.1 * k);
      const Vec7 w = Vec7::Constant(std::sin(0.3 * k));
      observer_update(cfg, o, p, w, 1e-3);
      EXPECT_LT((o.r - cfg.gain.cwiseProduct(p - o.integral)).norm(), 1e-12);
      if (d == ObserverDiscretization::kEuler) {
        EXPECT_LT((o.integral - (I_prev + (w + r_prev) * 1e-3)).norm(), 1e-12);
      } else {
        const Vec7 wp = k == 1 ? w : w_prev;
        EXPECT_LT((o.integral - (I_prev + (w + o.r + wp + r_prev) * 0.5e-3)).norm(), 1e-12);
      }
      I_prev = o.integral;
      r_prev = o.r;
      w_prev = w;
    }
  }
}

}  // namespace
}  // namespace lwrctl::firmware
