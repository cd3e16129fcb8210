// The clairvoyant detection bound of the collision study (sim_host/src/studies/
// detection_bound.hpp) against closed forms: a constant torque step on one joint with a
// constant diagonal M.
#include "studies/detection_bound.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/sim/description.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {
namespace {

using Mat7 = Eigen::Matrix<double, 7, 7>;

constexpr double kDt = 1e-3;

// M = diag(m), a torque tau on joint `j` from the first step on, `steps` steps (the first
// ends at kDt).
BoundTrace torque_step(const BoundSensors& s, const Vec7& m, int j, double tau, int steps) {
  BoundTrace tr;
  const Mat7 M = m.asDiagonal();
  Vec7 t = Vec7::Zero();
  t(j) = tau;
  for (int k = 1; k <= steps; ++k) bound_step(s, tr, k * kDt, kDt, M, t);
  return tr;
}

// The closed form of N samples: dv_k = a k with a = tau dt / M, dq_k = a dt k (k + 1) / 2,
// so SNR^2 = (a / sigma_qd)^2 N(N+1)(2N+1)/6 + (a dt / 2)^2 / var_q sum_k k^2 (k+1)^2.
double closed_form(double a, double sigma_qd, double var_q, int n) {
  const double N = n;
  double pos = 0;
  for (int k = 1; k <= n; ++k) pos += std::pow(k * (k + 1.0), 2);
  return std::sqrt(std::pow(a / sigma_qd, 2) * N * (N + 1) * (2 * N + 1) / 6 +
                   std::pow(a * kDt / 2, 2) / var_q * pos);
}

TEST(DetectionBound, TorqueStepMatchesTheClosedFormAndTheDelayDropsTheLastSamples) {
  const Vec7 m = (Vec7() << 3.1, 2.7, 1.4, 0.9, 0.2, 0.15, 0.02).finished();
  const int j = 3;
  const double tau = 4.0;
  BoundSensors s{2e-4, 1e-2, 65536, 0};
  const double res = 2 * std::numbers::pi / 65536;
  const double var_q = s.q_noise * s.q_noise + res * res / 12;
  const double a = tau * kDt / m(j);
  const BoundTrace tr = torque_step(s, m, j, tau, 30);
  ASSERT_EQ(tr.term.size(), 30u);
  EXPECT_NEAR(tr.dv(j), a * 30, 1e-12);
  EXPECT_NEAR(tr.dq(j), a * kDt * 30 * 31 / 2, 1e-15);
  // Deadline 8 ms: the samples of the states at 1..8 ms.
  const double snr8 = bound_snr(s, tr, 8e-3, kDt);
  EXPECT_NEAR(snr8, closed_form(a, s.qd_noise, var_q, 8), 1e-9 * snr8);
  // A delay of 2 cycles: the states at 1..6 ms by 8 ms.
  BoundSensors d = s;
  d.delay_cycles = 2;
  const BoundTrace trd = torque_step(d, m, j, tau, 30);
  EXPECT_NEAR(bound_snr(d, trd, 8e-3, kDt), closed_form(a, s.qd_noise, var_q, 6), 1e-9 * snr8);
  // Nothing before the first sample arrives.
  EXPECT_EQ(bound_snr(d, trd, 2.5e-3, kDt), 0.0);
  // The velocity samples alone (N = 8): the first sum; the same as with a huge q noise.
  const double snr8_qd = a / s.qd_noise * std::sqrt(8.0 * 9 * 17 / 6);
  EXPECT_NEAR(bound_snr(s, tr, 8e-3, kDt, true), snr8_qd, 1e-9 * snr8_qd);
  EXPECT_LT(bound_snr(s, tr, 8e-3, kDt, true), snr8);
  BoundSensors v = s;
  v.q_noise = 1e3;
  const BoundTrace trv = torque_step(v, m, j, tau, 8);
  EXPECT_NEAR(bound_snr(v, trv, 8e-3, kDt), snr8_qd, 1e-6 * snr8_qd);
  // Exact q (no noise, no quantization) sees any deviation: +inf.
  BoundSensors exact = s;
  exact.q_noise = 0;
  exact.encoder_counts_per_rev = 0;
  EXPECT_TRUE(std::isinf(bound_snr(exact, torque_step(exact, m, j, tau, 3), 3e-3, kDt)));
}

// The momentum goes through M^-1 with its coupling: a full SPD M, a torque on joint 1 moves
// every joint by M^-1 e_1.
TEST(DetectionBound, UsesTheInverseOfTheFullInertia) {
  Mat7 A = Mat7::Random();
  const Mat7 M = A * A.transpose() + Mat7::Identity();
  const BoundSensors s{1e3, 1e-2, 0, 0};
  BoundTrace tr;
  const Vec7 tau = Vec7::Unit(0) * 5.0;
  bound_step(s, tr, kDt, kDt, M, tau);
  const Vec7 dv = M.inverse() * tau * kDt;
  EXPECT_LT((tr.dv - dv).norm(), 1e-12 * dv.norm());
  EXPECT_NEAR(tr.term[0], dv.squaredNorm() / 1e-4 + (dv * kDt).squaredNorm() / 1e6,
              1e-9 * tr.term[0]);
}

// The bound's signal is the plant's: an impactor on the forearm of the unpowered arm
// (collision_test.cpp's rig), against the same arm without it (the same commanded torque,
// zero): the velocity difference follows dv = M(q)^-1 S (the model's M on the plant's q, eq. 1
// sign: tau_ext opposes the momentum it adds) over the first 10 ms of the contact.
TEST(DetectionBound, VelocityDeviationIsThePlantsOnARealImpact) {
  const RobotDescription d = load_description(default_description_path());
  const Vec7 q0 = (Vec7() << 0, 0.5, 0, -1.5, 0, 1.0, 0).finished();
  PlantOptions o;
  Impactor im;
  im.link = 4;
  im.point = Vec3(0.06, 0, 0.12);
  im.direction = Vec3(0.5, 0, -0.866);
  im.speed = 1.0;
  im.time = 0.05;
  im.lead = 0.02;
  o.impactors = {im};
  Plant hit(d, o), free(d, PlantOptions{});
  hit.reset(q0, Vec7::Zero());
  free.reset(q0, Vec7::Zero());
  const model::Params mp = model::nominal_params();
  model::Workspace w{};
  BoundTrace tr;
  const BoundSensors s{1e-4, 1e-2, 0, 0};
  int steps = 0;
  double worst = 0;
  while (hit.time() < 0.2 && steps < 10) {
    hit.step(Vec7::Zero());
    free.step(Vec7::Zero());
    if (hit.impacts()[0].first_time < 0) continue;
    model::update_dynamics(mp, w, hit.q(), hit.qd());
    bound_step(s, tr, hit.time(), hit.dt(), w.M, hit.tau_ext_impacts());
    ++steps;
    const Vec7 diff = hit.qd() - free.qd();
    worst = std::max(worst, (diff + tr.dv).norm() / tr.dv.norm());
  }
  ASSERT_EQ(steps, 10);
  std::printf("impact on link 4: |dv| %.3g rad/s after 10 ms, largest relative error %.3g\n",
              tr.dv.norm(), worst);
  EXPECT_GT(tr.dv.norm(), 0.05);  // a real impact, well above sigma_qd
  EXPECT_LT(worst, 0.05);
}

// The threshold: one-sided P(N > z) = rate dt / 3600 s (about 5.43 at 0.1 per hour, 1 ms),
// and Phi(SNR - z) is 1/2 at SNR = z.
TEST(DetectionBound, ThresholdAndProbability) {
  const double z = bound_threshold(0.1, kDt);
  EXPECT_NEAR(0.5 * std::erfc(z / std::numbers::sqrt2), 0.1 * kDt / 3600, 1e-3 * 0.1 * kDt / 3600);
  EXPECT_NEAR(z, 5.43, 0.01);
  EXPECT_DOUBLE_EQ(bound_probability(z, z), 0.5);
  EXPECT_NEAR(bound_probability(z + 1, z), 0.841345, 1e-6);
  EXPECT_NEAR(bound_probability(z - 2, z), 0.022750, 1e-6);
  EXPECT_EQ(bound_probability(std::numeric_limits<double>::infinity(), z), 1.0);
}

}  // namespace
}  // namespace lwrctl::sim
