// Sensor glitches on the closed loop (issue 8, section 1): a single implausible velocity
// sample must not reach the observer or the torque, and the safe-hold brake must never
// act on a velocity the guard has rejected.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "controller_rig.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

using test::max_task_error;
using test::Rig;

template <class T>
class Glitches : public ::testing::Test {};
using Stacks = ::testing::Types<CaseI, CaseII, CaseIII>;
TYPED_TEST_SUITE(Glitches, Stacks, test::StackNames);

// Issue 8's finding: one cycle with qd1 = 2.9 qd_max (inside the guard's 3x) made |r|
// about 300 N m, the fallback ran for 1.5 s and the tip error reached about 100 mm.
TYPED_TEST(Glitches, OneBadVelocitySampleDoesNotThrowTheArmOff) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  if constexpr (Stack::kHasForceTask) rig.plant.place_platform_at(rig.cfg.null_space.q_d);
  rig.start();
  for (int k = 0; k < 300; ++k) rig.cycle();
  const Vec7 q_before = rig.plant.q;
  double worst_error = 0.0;
  double worst_r = 0.0;
  bool flagged = false;
  for (int k = 0; k < 1500; ++k) {
    Input in = rig.input();
    if (k == 0) in.qd(0) = 2.9 * rig.ctrl.params().qd_max(0);
    const Output<Stack>& out = rig.ctrl.step(in);
    rig.plant.step(out.tau, Rig<Stack>::kDt);
    if (k == 0) flagged = out.status.has(Flag::kVelocityGlitch);
    EXPECT_FALSE(out.status.has(Flag::kFallback)) << k;
    EXPECT_EQ(out.mode, Mode::kTasks) << k;
    worst_error = std::max(worst_error, max_task_error(out));
    worst_r = std::max(worst_r, out.residual.cwiseAbs().maxCoeff());
  }
  EXPECT_TRUE(flagged);
  EXPECT_LT(worst_error, 1e-3);  // [m] (was ~0.1 m)
  EXPECT_LT(worst_r, 1.0);       // [N m] (was ~300 N m)
  EXPECT_LT((rig.plant.q - q_before).cwiseAbs().maxCoeff(), 1e-3);
}

// A velocity that keeps disagreeing with the positions is a broken sensor: safe hold
// after glitch_max_cycles, braking on the position difference.
TYPED_TEST(Glitches, PersistentlyInconsistentVelocityLeadsToSafeHold) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  rig.start();
  for (int k = 0; k < 50; ++k) rig.cycle();
  const int n = rig.cfg.sensing.max_replaced_cycles;
  for (int k = 0; k < n; ++k) {
    Input in = rig.input();
    in.qd(3) += 1.0;  // 1 rad/s off, far beyond qdd_plausible dt + qd_tolerance
    const Output<Stack>& out = rig.ctrl.step(in);
    rig.plant.step(out.tau, Rig<Stack>::kDt);
    EXPECT_TRUE(out.status.has(Flag::kVelocityGlitch));
    EXPECT_EQ(out.mode == Mode::kSafeHold, k == n - 1) << k;
    if (k == n - 1) {
      EXPECT_TRUE(out.status.has(Flag::kVelocityInconsistent));
    }
  }
  // A consistent velocity again: back to the tasks at once.
  const Output<Stack>& out = rig.cycle();
  EXPECT_EQ(out.mode, Mode::kTasks);
}

// Issue 8's finding: 50 cycles of qd1 = 1e308 (flagged invalid) moved a resting arm
// 0.11 rad, because the brake used the rejected velocity; the same burst as NaN moved it 0.
TYPED_TEST(Glitches, SafeHoldBrakeIgnoresRejectedVelocity) {
  using Stack = TypeParam;
  for (const double bad : {1e308, std::numeric_limits<double>::quiet_NaN()}) {
    Rig<Stack> rig;
    rig.start();
    for (int k = 0; k < 100; ++k) rig.cycle();
    const Vec7 q_before = rig.plant.q;
    for (int k = 0; k < 50; ++k) {
      Input in = rig.input();
      in.qd(0) = bad;
      const Output<Stack>& out = rig.ctrl.step(in);
      ASSERT_EQ(out.mode, Mode::kSafeHold);
      ASSERT_TRUE(out.tau.allFinite());
      rig.plant.step(out.tau, Rig<Stack>::kDt);
    }
    // Gravity of the last valid q plus a brake on the position difference: the resting
    // arm stays where it was (within the drift of 50 ms of gravity compensation).
    EXPECT_LT((rig.plant.q - q_before).cwiseAbs().maxCoeff(), 1e-3) << bad;
  }
}

// Normal closed loops never see a glitch: the plausibility bounds hold for physical motion.
// The model plant's push is a step of 30 N (a human push ramps): where the step falls inside
// a cycle, a noiseless encoder has not moved far enough yet to show the velocity change is
// real, so at most one sample at each step is replaced, and the tasks run throughout.
TYPED_TEST(Glitches, NoFalseGlitchDuringAPush) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  rig.plant.push.frame = model::Frame::kLink4;
  rig.plant.push.force = model::Vec3(0.0, 30.0, 0.0);
  rig.plant.push.begin = 0.2;
  rig.plant.push.end = 1.2;
  rig.start();
  int replaced = 0;
  for (int k = 0; k < 2000; ++k) {
    const Output<Stack>& out = rig.cycle();
    ASSERT_EQ(out.mode, Mode::kTasks) << k;
    ASSERT_FALSE(out.status.has(Flag::kPositionGlitch)) << k;
    if (out.status.has(Flag::kVelocityGlitch)) {
      ++replaced;
      const bool at_a_step = std::abs(k - 200) <= 1 || std::abs(k - 1200) <= 1;
      EXPECT_TRUE(at_a_step) << k;
    }
  }
  EXPECT_LE(replaced, 2);
}

}  // namespace
}  // namespace lwrctl::firmware
