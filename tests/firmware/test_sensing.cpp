// Plausibility of the joint measurements (issue 18, sensing.hpp) on the model plant: a
// single-sample glitch of q or of qd, of any size up to 0.2 rad / 3 qd_max, in any joint
// of any case, must reach neither the torque nor the observer; noise inside the stated
// sensor model must never be taken for a glitch; a broken channel leads to the safe hold;
// and the safe hold stops an arm moving at 10x qd_max, also outside the position range.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>

#include "controller_rig.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

using test::max_task_error;
using test::Rig;

template <class T>
class Sensing : public ::testing::Test {};
TYPED_TEST_SUITE(Sensing, test::PaperCases, test::StackNames);

struct GlitchEffect {
  double task_error = 0.0;  // largest task error after the glitch [m or rad]
  double residual = 0.0;    // largest |r_j| after the glitch [N m]
  bool fallback = false;
  bool not_tasks = false;
  bool flagged = false;
};

// One glitch of `size` in joint j's q (channel 0) or qd (channel 1) at rest at the paper
// pose (Case I in contact with its platform), then 600 cycles.
template <class Stack>
GlitchEffect glitch_run(int joint, int channel, double size) {
  Rig<Stack> rig;
  if constexpr (Stack::kHasForceTask) rig.plant.place_platform_at(rig.cfg.null_space.q_d);
  rig.start();
  // Case I: let the force task press first (the contact force settles in about 1 s).
  const int settle = Stack::kHasForceTask ? 1500 : 200;
  for (int k = 0; k < settle; ++k) (void)rig.cycle();
  GlitchEffect g;
  const double e0 = max_task_error(rig.ctrl.step(rig.input()));
  for (int k = 0; k < 600; ++k) {
    Input in = rig.input();
    if (k == 0) (channel == 0 ? in.q : in.qd)(joint) += size;
    const Output<Stack>& out = rig.ctrl.step(in);
    rig.plant.step(out.tau, Rig<Stack>::kDt);
    if (k == 0)
      g.flagged = out.status.has(channel == 0 ? Flag::kPositionGlitch : Flag::kVelocityGlitch);
    g.fallback = g.fallback || out.status.has(Flag::kFallback);
    g.not_tasks = g.not_tasks || out.mode != Mode::kTasks;
    g.task_error = std::max(g.task_error, max_task_error(out) - e0);
    g.residual = std::max(g.residual, out.residual.cwiseAbs().maxCoeff());
  }
  return g;
}

// Issue 18's done-when: any single-sample glitch of q up to 0.2 rad or of qd up to 3
// qd_max, in any joint of any case: task error below 1 mm, |r| below 2 N m, no fallback.
// Issue 18's findings on the old velocity check: q2 + 0.002 rad in Case III gave 1499
// cycles of fallback and |r| 161 N m; q2 + 0.2 rad in Case II a safe hold that never ended.
TYPED_TEST(Sensing, NoSingleGlitchReachesTheTorqueOrTheObserver) {
  using Stack = TypeParam;
  const Vec7 qd_max = model::nominal_params().qd_max;
  double worst_error = 0.0, worst_r = 0.0;
  int runs = 0, flagged = 0;
  const auto record = [&](const GlitchEffect& g, const std::string& what) {
    SCOPED_TRACE(what);
    EXPECT_FALSE(g.fallback);
    EXPECT_FALSE(g.not_tasks);
    worst_error = std::max(worst_error, g.task_error);
    worst_r = std::max(worst_r, g.residual);
    flagged += g.flagged ? 1 : 0;
    ++runs;
    if (g.residual >= 2.0 || g.task_error >= 1e-3 || g.not_tasks)
      std::printf("  %s: error %.3g mm, |r| %.3g N m, flagged %d, left the tasks %d\n",
                  what.c_str(), 1e3 * g.task_error, g.residual, g.flagged, g.not_tasks);
  };
  for (int j = 0; j < 7; ++j) {
    const std::string joint = std::to_string(j + 1);
    for (const double size : {2e-4, 2e-3, 0.02, 0.2, -0.2})
      record(glitch_run<Stack>(j, 0, size), "q" + joint + " + " + std::to_string(size));
    for (const double factor : {0.05, 0.3, 1.0, 3.0, -3.0})
      record(glitch_run<Stack>(j, 1, factor * qd_max(j)),
             "qd" + joint + " + " + std::to_string(factor) + " qd_max");
  }
  {
    Rig<Stack> rig;
    rig.start();
    (void)rig.cycle();
    std::printf(
        "velocity gate's unmodelled acceleration w_j at the start pose: %s rad/s^2, M_jj %s\n",
        ::testing::PrintToString(rig.ctrl.sensing().unmodelled_acceleration.transpose()).c_str(),
        ::testing::PrintToString(rig.ctrl.model_workspace().M.diagonal().transpose()).c_str());
  }
  std::printf(
      "%d single-sample glitches (q up to 0.2 rad, qd up to 3 qd_max): %d flagged, "
      "largest task error change %.3g mm, largest |r| %.3g N m\n",
      runs, flagged, 1e3 * worst_error, worst_r);
  EXPECT_LT(worst_error, 1e-3);
  EXPECT_LT(worst_r, 2.0);
  EXPECT_GT(flagged, runs / 2);  // the large ones are caught, not merely harmless
}

// Noise and quantization inside the stated sensor model are never taken for a glitch,
// also during a push (the model's own prediction does not know the push).
TYPED_TEST(Sensing, NoiseInsideTheStatedModelIsNoGlitch) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  rig.cfg.sensing = SensorModel{};  // the design region: 2e-4 rad, 2e-2 rad/s, 2^16 counts
  if constexpr (Stack::kHasForceTask) rig.plant.place_platform_at(rig.cfg.null_space.q_d);
  rig.plant.push.frame = model::Frame::kLink4;
  rig.plant.push.force = model::Vec3(0.0, 30.0, 0.0);
  rig.plant.push.begin = 0.5;
  rig.plant.push.end = 1.5;
  rig.start();
  std::mt19937_64 rng(18);
  std::normal_distribution<double> n(0.0, 1.0);
  const double res = 2.0 * 3.14159265358979 / rig.cfg.sensing.encoder_counts_per_rev;
  int glitches = 0;
  double r_max = 0.0;
  for (int k = 0; k < 2000; ++k) {
    Input in = rig.input();
    for (int j = 0; j < 7; ++j) {
      in.q(j) = std::round(in.q(j) / res) * res + rig.cfg.sensing.q_noise * n(rng);
      in.qd(j) += rig.cfg.sensing.qd_noise * n(rng);
    }
    const Output<Stack>& out = rig.ctrl.step(in);
    rig.plant.step(out.tau, Rig<Stack>::kDt);
    ASSERT_EQ(out.mode, Mode::kTasks) << k;
    if (out.status.has(Flag::kVelocityGlitch) || out.status.has(Flag::kPositionGlitch)) ++glitches;
    r_max = std::max(r_max, out.residual.cwiseAbs().maxCoeff());
  }
  std::printf(
      "2000 cycles of noise at the stated model's bounds with a 30 N push: %d cycles "
      "with a replaced channel, |r| <= %.3g N m\n",
      glitches, r_max);
  // At 5 sigma, 14 channels x 2000 cycles: a false replacement about once in 3.5e6.
  EXPECT_LE(glitches, 2);
}

// A channel that stays implausible is a broken sensor: the safe hold, for as long as it
// disagrees; then the tasks again at once.
TYPED_TEST(Sensing, StuckPositionLeadsToSafeHold) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  rig.start();
  for (int k = 0; k < 50; ++k) (void)rig.cycle();
  const int n = rig.cfg.sensing.max_replaced_cycles;
  const double offset = 0.05;  // q4 reads 0.05 rad off from now on (an encoder fault)
  for (int k = 0; k < n + 20; ++k) {
    Input in = rig.input();
    in.q(3) += offset;
    const Output<Stack>& out = rig.ctrl.step(in);
    rig.plant.step(out.tau, Rig<Stack>::kDt);
    ASSERT_TRUE(out.status.has(Flag::kPositionGlitch)) << k;
    EXPECT_EQ(out.mode == Mode::kSafeHold, k >= n - 1) << k;
  }
  const Output<Stack>& out = rig.cycle();  // the fault is gone
  EXPECT_EQ(out.mode, Mode::kTasks);
}

// A configured sensor model out of range is refused.
TEST(SensingConfig, RangesAreChecked) {
  Controller<CaseIII> c(model::nominal_params());
  auto cfg = default_config<CaseIII>();
  ASSERT_EQ(c.configure(cfg), Status::kOk);
  const auto refused = [&](auto spoil) {
    auto bad = cfg;
    spoil(bad.sensing);
    return c.configure(bad) == Status::kInvalidSafetyLimit;
  };
  EXPECT_TRUE(refused([](SensorModel& m) { m.q_noise = -1e-4; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.q_noise = 1.0; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.qd_noise = std::nan(""); }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.encoder_counts_per_rev = 10; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.gate_sigmas = 1.0; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.unmodelled_torque(2) = -1.0; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.prediction_delay_cycles = 4; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.bias_time = 0.0; }));
  EXPECT_TRUE(refused([](SensorModel& m) { m.max_replaced_cycles = 0; }));
  auto loop = cfg;
  loop.loop.damping_bound = 0.0;
  EXPECT_EQ(c.configure(loop), Status::kGainOutOfRange);
  loop.loop = LoopDesign::for_margin_and_delay(0.6, 4);
  EXPECT_EQ(c.configure(loop), Status::kGainOutOfRange);
  loop.loop = LoopDesign::for_margin_and_delay(0.6, 2);  // the default design
  EXPECT_NEAR(loop.loop.damping_bound, LoopDesign{}.damping_bound, 1e-12);
  EXPECT_NEAR(loop.loop.stiffness_bound, LoopDesign{}.stiffness_bound, 1e-12);
  EXPECT_EQ(c.configure(loop), Status::kOk);
}

// The force sensor's bias is tared at start() when the tool is free, refused in contact.
TEST(SensingForce, BiasIsTaredAtStart) {
  Rig<CaseI> rig;
  rig.cfg.sensing.tare_force_at_start = true;
  rig.start();
  Controller<CaseI> c(model::nominal_params());
  ASSERT_EQ(c.configure(rig.cfg), Status::kOk);
  const Vec3 bias(0.3, -0.4, 0.8);
  ASSERT_EQ(c.start(rig.plant.q, rig.plant.qd, bias), Status::kOk);
  Input in = rig.input();
  in.f_tip = bias + Vec3(0.0, 0.0, -2.0);  // 2 N pressing, as read with the bias
  const auto& out = c.step(in);
  EXPECT_NEAR(out.force_error, rig.cfg.tasks[0].target.f_d - (-2.0), 1e-12);
  EXPECT_EQ(c.start(rig.plant.q, rig.plant.qd, Vec3(0.0, 0.0, -5.0)), Status::kInvalidInput);
}

// The safe hold stops an arm moving at 10x qd_max within its torque limits, also when it
// leaves the position range (issue 18: the brake was clipped to qd_max, scaled, and absent
// outside the range, and the arm reached Bullet's 100 rad/s clamp).
TYPED_TEST(Sensing, SafeHoldStopsAFastArmAlsoOutsideTheRange) {
  using Stack = TypeParam;
  const model::Params p = model::nominal_params();
  for (const bool towards_limit : {false, true}) {
    Rig<Stack> rig;
    rig.start();
    for (int k = 0; k < 20; ++k) (void)rig.cycle();
    // Every joint at 10 qd_max; towards_limit: moving out of its range from 0.1 rad inside.
    for (int j = 0; j < 7; ++j) {
      const double dir = j % 2 == 0 ? 1.0 : -1.0;
      rig.plant.qd(j) = 10.0 * dir * p.qd_max(j);
      if (towards_limit) rig.plant.q(j) = (dir > 0 ? p.q_max(j) : p.q_min(j)) - dir * 0.1;
    }
    bool left_range = false;
    int cycles = 0;
    double peak_ratio = 0.0;
    // The brake is dissipative: with gravity compensated at the measured q (exact on the
    // model plant) the kinetic energy never rises while it brakes.
    model::Workspace ws{};
    const auto energy = [&] {
      model::update_dynamics(p, ws, rig.plant.q, rig.plant.qd);
      return 0.5 * rig.plant.qd.dot(ws.M * rig.plant.qd);
    };
    double e_prev = energy(), worst_rise = 0.0;
    for (; cycles < 5000; ++cycles) {
      // An invalid force reading in every cycle keeps the controller in the safe hold (a
      // valid input would resume the tasks), with q and qd as measured.
      Input in = rig.input();
      in.f_tip(0) = std::numeric_limits<double>::quiet_NaN();
      const Output<Stack>& out = rig.ctrl.step(in);
      ASSERT_EQ(out.mode, Mode::kSafeHold);
      ASSERT_TRUE(out.tau.allFinite());
      for (int j = 0; j < 7; ++j) ASSERT_LE(std::abs(out.tau(j)), p.tau_max(j) + 1e-9);
      rig.plant.step(out.tau, Rig<Stack>::kDt);
      const double e = energy();
      if (cycles > 2) worst_rise = std::max(worst_rise, (e - e_prev) / std::max(e_prev, 1e-9));
      e_prev = e;
      for (int j = 0; j < 7; ++j) {
        peak_ratio = std::max(peak_ratio, std::abs(rig.plant.qd(j)) / p.qd_max(j));
        left_range = left_range || rig.plant.q(j) > p.q_max(j) || rig.plant.q(j) < p.q_min(j);
      }
      if (cycles % 50 == 0 && std::getenv("LWRCTL_TEST_VERBOSE") != nullptr)
        std::printf("  %4d ms mode %d qd/qd_max %s tau %s\n", cycles, static_cast<int>(out.mode),
                    ::testing::PrintToString(Vec7(rig.plant.qd.cwiseQuotient(p.qd_max)).transpose())
                        .c_str(),
                    ::testing::PrintToString(out.tau.transpose()).c_str());
      if (rig.plant.qd.cwiseAbs().maxCoeff() < 1e-2) break;
    }
    std::printf(
        "safe hold from 10 qd_max%s: at rest (|qd| < 0.01 rad/s) after %d ms, peak %.3g "
        "qd_max (the wrist takes energy from the shoulder), kinetic energy rose by at "
        "most %.2g per cycle, left the position range: %s\n",
        towards_limit ? " towards the limits" : "", cycles, peak_ratio, worst_rise,
        left_range ? "yes" : "no");
    EXPECT_LT(rig.plant.qd.cwiseAbs().maxCoeff(), 1e-2);
    EXPECT_LT(cycles, 2000);
    EXPECT_LT(worst_rise, 1e-3);  // dissipative (the model plant's RK4 leaves ~1e-6)
    if (towards_limit) {
      EXPECT_TRUE(left_range);  // the case the issue describes
    }
  }
}

}  // namespace
}  // namespace lwrctl::firmware
