// The velocity estimator of the sensing design (sensing.hpp, SensorModel::estimator; issue
// 18): its gains are the optimum of their structure, off and with exact sensors it changes
// nothing, a single glitch reaches neither the torque nor the observer through it, and on
// noisy sensors it brings the arm closer to its noiseless twin than the checked
// measurements do.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "controller_rig.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

using test::max_task_error;
using test::Rig;

template <class T>
class SensingEstimator : public ::testing::Test {};
TYPED_TEST_SUITE(SensingEstimator, test::PaperCases, test::StackNames);

// RMS velocity error of the filter with gains g on a double integrator driven by white
// acceleration of sigma_a (constant over a cycle), measured with white noise of sigma_q and
// sigma_qd, the model acceleration unknown (a = 0, as the filter's process noise says).
double velocity_error_rms(const EstimatorGains& g, double sigma_q, double sigma_qd, double sigma_a,
                          double dt) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  SensingState s{};
  s.q_used.setZero();
  s.qd_used.setZero();
  Vec7 q = Vec7::Zero(), v = Vec7::Zero();
  double sum = 0.0;
  int count = 0;
  for (int k = 0; k < 40000; ++k) {
    for (int j = 0; j < 7; ++j) {
      const double a = sigma_a * n(rng);
      q(j) += (v(j) + 0.5 * a * dt) * dt;
      v(j) += a * dt;
    }
    Vec7 zq = q, zv = v;
    for (int j = 0; j < 7; ++j) {
      zq(j) += sigma_q * n(rng);
      zv(j) += sigma_qd * n(rng);
    }
    s.q_used = zq;
    s.qd_used = zv;
    estimator_update(g, s, zq, zv, SensingResult{}, dt);
    if (k >= 2000) {
      sum += (s.qd_estimate - v).squaredNorm();
      count += 7;
    }
  }
  return std::sqrt(sum / count);
}

// The steady-state gains minimize the error variance among filters of their structure:
// the same filter with its gains scaled by 0.7 or 1.4 does worse, and it beats the raw
// velocity channel by far when the process noise is small against the measurement's.
TEST(SensingEstimatorGains, AreTheOptimumOfTheirStructure) {
  const double dt = 1e-3, sigma_q = 2e-4, sigma_qd = 2e-2, sigma_a = 1.0;
  EstimatorGains g{};
  g.passthrough = false;
  for (auto& j : g.joint) j = estimator_gains(sigma_q, sigma_qd, sigma_a, dt);
  const double best = velocity_error_rms(g, sigma_q, sigma_qd, sigma_a, dt);
  std::printf(
      "steady-state gains: K = [%.4g %.4g; %.4g %.4g], velocity error %.3g rad/s "
      "RMS against %.3g measured\n",
      g.joint[0].both[0][0], g.joint[0].both[0][1], g.joint[0].both[1][0], g.joint[0].both[1][1],
      best, sigma_qd);
  EXPECT_LT(best, 0.4 * sigma_qd);
  for (const double scale : {0.7, 1.4}) {
    EstimatorGains h = g;
    for (auto& j : h.joint)
      for (auto& row : j.both)
        for (double& k : row) k *= scale;
    EXPECT_GT(velocity_error_rms(h, sigma_q, sigma_qd, sigma_a, dt), 1.01 * best) << scale;
  }
  // Exact measurements: taken as they are.
  const JointEstimatorGains exact = estimator_gains(0.0, 0.0, sigma_a, dt);
  EXPECT_EQ(exact.both[0][0], 1.0);
  EXPECT_EQ(exact.both[1][1], 1.0);
  EXPECT_EQ(exact.both[0][1], 0.0);
  EXPECT_EQ(exact.both[1][0], 0.0);
}

// With exact sensors stated the estimator passes the measurements through: the same
// torques, bit for bit, as without it, through a push.
TYPED_TEST(SensingEstimator, ExactSensorsChangeNothing) {
  using Stack = TypeParam;
  Rig<Stack> off, on;
  on.cfg.sensing.estimator = true;
  for (Rig<Stack>* r : {&off, &on}) {
    if constexpr (Stack::kHasForceTask) r->plant.place_platform_at(r->cfg.null_space.q_d);
    r->plant.push.frame = model::Frame::kLink4;
    r->plant.push.force = model::Vec3(0.0, 20.0, 0.0);
    r->plant.push.begin = 0.1;
    r->plant.push.end = 0.4;
    r->start();
  }
  for (int k = 0; k < 600; ++k) {
    const Output<Stack>& a = off.cycle();
    const Output<Stack>& b = on.cycle();
    ASSERT_EQ(a.tau, b.tau) << k;
    ASSERT_EQ(a.residual, b.residual) << k;
  }
}

// Noise at the stated model's bounds (2^16 counts, 2e-4 rad, 2e-2 rad/s) during a 20 N
// push: the arm's true deviation from its noiseless twin, and the noise of the residual,
// with and without the estimator.
struct NoiseFloor {
  double q_deviation = 0.0;    // RMS over joints and cycles of |q - q_twin| [rad]
  double tip_deviation = 0.0;  // RMS of |x - x_twin| of the tool tip [m]
  double residual = 0.0;       // RMS of r - r_twin [N m]
  bool left_tasks = false;
};
template <class Stack>
NoiseFloor noise_floor(bool estimator) {
  Rig<Stack> twin, noisy;
  noisy.cfg.sensing = SensorModel{};
  noisy.cfg.sensing.estimator = estimator;
  for (Rig<Stack>* r : {&twin, &noisy}) {
    if constexpr (Stack::kHasForceTask) r->plant.place_platform_at(r->cfg.null_space.q_d);
    r->plant.push.frame = model::Frame::kLink4;
    r->plant.push.force = model::Vec3(0.0, 20.0, 0.0);
    r->plant.push.begin = 0.5;
    r->plant.push.end = 2.5;
    r->start();
  }
  std::mt19937_64 rng(18);
  std::normal_distribution<double> n(0.0, 1.0);
  const double res = 2.0 * 3.14159265358979 / noisy.cfg.sensing.encoder_counts_per_rev;
  NoiseFloor f;
  double sq = 0.0, sr = 0.0, sx = 0.0;
  model::Workspace wa{}, wb{};
  int count = 0;
  for (int k = 0; k < 2500; ++k) {
    const Output<Stack>& a = twin.cycle();
    Input in = noisy.input();
    for (int j = 0; j < 7; ++j) {
      in.q(j) = std::round(in.q(j) / res) * res + noisy.cfg.sensing.q_noise * n(rng);
      in.qd(j) += noisy.cfg.sensing.qd_noise * n(rng);
    }
    const Output<Stack>& b = noisy.ctrl.step(in);
    noisy.plant.step(b.tau, Rig<Stack>::kDt);
    f.left_tasks = f.left_tasks || b.mode != Mode::kTasks;
    if (k >= 1000) {  // the constant part of the push
      sq += (noisy.plant.q - twin.plant.q).squaredNorm();
      sr += (b.residual - a.residual).squaredNorm();
      model::update_kinematics(model::nominal_params(), wa, twin.plant.q);
      model::update_kinematics(model::nominal_params(), wb, noisy.plant.q);
      const auto tool = model::index(model::Frame::kTool);
      sx += 7.0 * (wb.frame[tool].p - wa.frame[tool].p).squaredNorm();
      count += 7;
    }
  }
  f.q_deviation = std::sqrt(sq / count);
  f.residual = std::sqrt(sr / count);
  f.tip_deviation = std::sqrt(sx / count);
  return f;
}

TYPED_TEST(SensingEstimator, LowersTheNoiseFloor) {
  using Stack = TypeParam;
  const NoiseFloor off = noise_floor<Stack>(false);
  const NoiseFloor on = noise_floor<Stack>(true);
  std::printf(
      "noise at the stated bounds, 20 N push: |q - q_twin| %.3g -> %.3g rad RMS, tool "
      "tip %.3g -> %.3g mm RMS, |r - r_twin| %.3g -> %.3g N m RMS (estimator off -> on)\n",
      off.q_deviation, on.q_deviation, 1e3 * off.tip_deviation, 1e3 * on.tip_deviation,
      off.residual, on.residual);
  EXPECT_FALSE(off.left_tasks);
  EXPECT_FALSE(on.left_tasks);
  EXPECT_LT(on.tip_deviation, 0.85 * off.tip_deviation);
  EXPECT_LT(on.residual, 0.5 * off.residual);
}

// Issue 18's glitch goal with the estimator on (the design region's model stated, exact
// measurements): q up to 0.2 rad, qd up to 3 qd_max, one sample, any joint: no fallback,
// task error change below 1 mm, |r| below 2 N m.
TYPED_TEST(SensingEstimator, NoSingleGlitchReachesTheTorqueOrTheObserver) {
  using Stack = TypeParam;
  const Vec7 qd_max = model::nominal_params().qd_max;
  double worst_error = 0.0, worst_r = 0.0;
  for (int j = 0; j < 7; ++j) {
    for (int channel = 0; channel < 2; ++channel) {
      for (const double sign : {1.0, -1.0}) {
        const double size = sign * (channel == 0 ? 0.2 : 3.0 * qd_max(j));
        Rig<Stack> rig;
        rig.cfg.sensing = SensorModel{};
        rig.cfg.sensing.estimator = true;
        if constexpr (Stack::kHasForceTask) rig.plant.place_platform_at(rig.cfg.null_space.q_d);
        rig.start();
        for (int k = 0; k < (Stack::kHasForceTask ? 1500 : 200); ++k) (void)rig.cycle();
        const double e0 = max_task_error(rig.ctrl.step(rig.input()));
        for (int k = 0; k < 600; ++k) {
          Input in = rig.input();
          if (k == 0) (channel == 0 ? in.q : in.qd)(j) += size;
          const Output<Stack>& out = rig.ctrl.step(in);
          rig.plant.step(out.tau, Rig<Stack>::kDt);
          SCOPED_TRACE("joint " + std::to_string(j + 1) + (channel == 0 ? " q" : " qd"));
          ASSERT_EQ(out.mode, Mode::kTasks) << k;
          worst_error = std::max(worst_error, max_task_error(out) - e0);
          worst_r = std::max(worst_r, out.residual.cwiseAbs().maxCoeff());
        }
      }
    }
  }
  std::printf(
      "28 single-sample glitches with the estimator: largest task error change %.3g mm, "
      "largest |r| %.3g N m\n",
      1e3 * worst_error, worst_r);
  EXPECT_LT(worst_error, 1e-3);
  EXPECT_LT(worst_r, 2.0);
}

TEST(SensingEstimatorConfig, RangesAreChecked) {
  Controller<CaseIII> c(model::nominal_params());
  auto cfg = default_config<CaseIII>();
  cfg.sensing.estimator = true;
  ASSERT_EQ(c.configure(cfg), Status::kOk);
  auto bad = cfg;
  bad.sensing.estimator_process_scale = 0.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidSafetyLimit);
  bad.sensing.estimator_process_scale = 1e3;
  EXPECT_EQ(c.configure(bad), Status::kInvalidSafetyLimit);
  bad = cfg;
  bad.sensing.unmodelled_torque(6) = 0.0;  // a filter that would never follow joint 7
  EXPECT_EQ(c.configure(bad), Status::kInvalidSafetyLimit);
  bad.sensing.estimator = false;  // without the estimator the check accepts it
  EXPECT_EQ(c.configure(bad), Status::kOk);
}

}  // namespace
}  // namespace lwrctl::firmware
