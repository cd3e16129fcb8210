// Stale joint or force data (issue 9 section 5): the I/O layer marks what did not arrive
// this cycle (Input::joints_fresh, force_fresh). The ladder of SafetyConfig: repeat the
// previous torque for at most stale_hold_cycles, then the safe hold with the brake on the
// joints with fresh data, then a latched fault that only clear_fault() leaves.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "controller_rig.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

using test::Rig;

template <class T>
class StaleData : public ::testing::Test {};
using Stacks = ::testing::Types<CaseI, CaseII, CaseIII>;
TYPED_TEST_SUITE(StaleData, Stacks, test::StackNames);

// The plant keeps moving under the torque it got; the measurement of joint `joint` is
// the one of the last fresh cycle, as a CANopen master keeps the last TPDO.
template <class Stack>
struct StaleRig : Rig<Stack> {
  Input last_fresh{};
  Input measure(std::uint8_t fresh_mask, bool force_fresh = true) {
    Input in = this->input();
    for (int j = 0; j < 7; ++j) {
      if (((fresh_mask >> j) & 1u) == 0) {
        in.q(j) = last_fresh.q(j);
        in.qd(j) = last_fresh.qd(j);
      }
    }
    if (!force_fresh) in.f_tip = last_fresh.f_tip;
    in.joints_fresh = fresh_mask;
    in.force_fresh = force_fresh;
    if (fresh_mask == 0x7F && force_fresh) last_fresh = in;
    return in;
  }
};

TYPED_TEST(StaleData, LadderHoldThenSafeHoldThenLatchedFault) {
  using Stack = TypeParam;
  StaleRig<Stack> rig;
  if constexpr (Stack::kHasForceTask) rig.plant.place_platform_at(rig.cfg.null_space.q_d);
  rig.start();
  Vec7 tau_last{};
  for (int k = 0; k < 200; ++k) {
    const auto& out = rig.ctrl.step(rig.measure(0x7F));
    tau_last = out.tau;
    rig.plant.step(out.tau, Rig<Stack>::kDt);
  }
  const SafetyConfig& s = rig.cfg.safety;
  const Vec7 r_before = rig.ctrl.observer().r;
  // Joint 4's feedback stops arriving.
  const std::uint8_t mask = 0x7F & ~(1u << 3);
  for (int k = 1; k <= s.stale_fault_cycles + 5; ++k) {
    const auto& out = rig.ctrl.step(rig.measure(mask));
    SCOPED_TRACE(k);
    ASSERT_TRUE(out.tau.allFinite());
    EXPECT_TRUE(out.status.has(Flag::kStaleData));
    EXPECT_EQ(out.status.stale_joints, 1u << 3);
    if (k <= s.stale_hold_cycles) {
      EXPECT_EQ(out.mode, Mode::kHoldTorque);
      EXPECT_EQ(out.tau, tau_last);  // exactly the previous torque
    } else if (k <= s.stale_fault_cycles) {
      EXPECT_EQ(out.mode, Mode::kSafeHold);
    } else {
      EXPECT_EQ(out.mode, Mode::kFault);
      EXPECT_TRUE(out.status.has(Flag::kFaultLatched));
    }
    EXPECT_EQ(rig.ctrl.observer().r, r_before);  // frozen
    rig.plant.step(out.tau, Rig<Stack>::kDt);
  }
  EXPECT_TRUE(rig.ctrl.fault_latched());
  // Fresh data again: the fault stays latched (recovery only through an explicit reset).
  for (int k = 0; k < 50; ++k) {
    const auto& out = rig.ctrl.step(rig.measure(0x7F));
    EXPECT_EQ(out.mode, Mode::kFault);
    EXPECT_FALSE(out.status.has(Flag::kStaleData));
    rig.plant.step(out.tau, Rig<Stack>::kDt);
  }
  rig.ctrl.clear_fault();
  EXPECT_FALSE(rig.ctrl.fault_latched());
  const auto& out = rig.ctrl.step(rig.measure(0x7F));
  EXPECT_EQ(out.mode, Mode::kTasks);
  EXPECT_FALSE(out.status.has(Flag::kFaultLatched));
}

// A dropout as long as the hold leaves the tasks nearly undisturbed and the observer
// continuous; longer is the safe hold (the push is no longer compensated, the arm yields
// for that time), and the tasks resume by themselves afterwards.
TYPED_TEST(StaleData, ShortDropoutsRecoverWithoutReset) {
  using Stack = TypeParam;
  StaleRig<Stack> rig;
  if constexpr (Stack::kHasForceTask) rig.plant.place_platform_at(rig.cfg.null_space.q_d);
  rig.start();
  // Loaded: a 20 N push on the upper arm, compensated through the observer (eq. 21-25).
  rig.plant.tau_ext = rig.plant.push_torque(model::Frame::kLink3, Vec3(0.0, 20.0, 0.0));
  for (int k = 0; k < 1500; ++k)
    rig.plant.step(rig.ctrl.step(rig.measure(0x7F)).tau, Rig<Stack>::kDt);
  const SafetyConfig& s = rig.cfg.safety;
  for (const int length : {1, s.stale_hold_cycles, s.stale_hold_cycles + 1, s.stale_fault_cycles}) {
    SCOPED_TRACE(length);
    for (int k = 0; k < length; ++k) {
      const auto& out = rig.ctrl.step(rig.measure(0x00, false));  // nothing arrived
      EXPECT_NE(out.mode, Mode::kFault);
      rig.plant.step(out.tau, Rig<Stack>::kDt);
    }
    double worst = 0.0;
    double worst_r = 0.0;
    for (int k = 0; k < 500; ++k) {
      const auto& out = rig.ctrl.step(rig.measure(0x7F));
      EXPECT_FALSE(out.status.has(Flag::kStaleData));
      if (k > 0) {
        EXPECT_EQ(out.mode, Mode::kTasks) << k;
      }
      for (std::size_t t = 0; t < out.task_error.size(); ++t)
        if (Stack::kTables.tasks[t].kind != TaskKind::kForce)
          worst = std::max(worst, out.task_error[t].cwiseAbs().maxCoeff());
      worst_r = std::max(worst_r, (out.residual + rig.plant.tau_ext).cwiseAbs().maxCoeff());
      rig.plant.step(out.tau, Rig<Stack>::kDt);
    }
    std::printf(
        "  dropout of %d cycles: max task error after it %.3g m, max |r + tau_ext| %.3g N m\n",
        length, worst, worst_r);
    // A 20 ms safe hold lets the arm sag a little under gravity compensation alone.
    EXPECT_LT(worst, length <= s.stale_hold_cycles ? 1e-6 : 2e-3);
    EXPECT_LT(worst_r, 0.1);  // re-anchored: the estimate continues, no jump
    EXPECT_FALSE(rig.ctrl.fault_latched());
  }
}

// In the safe hold of stale data only the joints with fresh data are braked; the stale
// joint gets gravity compensation without a brake (its velocity is unknown).
TEST(StaleDataBrake, StaleJointIsNotBraked) {
  StaleRig<CaseIII> rig;
  rig.start();
  for (int k = 0; k < 50; ++k) rig.plant.step(rig.ctrl.step(rig.measure(0x7F)).tau, 1e-3);
  const SafetyConfig& s = rig.cfg.safety;
  const std::uint8_t mask = 0x7F & ~(1u << 1);  // joint 2 stale
  rig.plant.qd.setConstant(0.2);                // a motion the brake must act on
  for (int k = 0; k <= s.stale_hold_cycles; ++k) (void)rig.ctrl.step(rig.measure(mask));
  const Input in = rig.measure(mask);
  const auto& out = rig.ctrl.step(in);
  ASSERT_EQ(out.mode, Mode::kSafeHold);
  // The safe hold's gravity is that of the measured (plausible) q.
  model::Workspace ws{};
  Vec7 g_now;
  model::inverse_dynamics(model::nominal_params(), ws, in.q, Vec7::Zero(), Vec7::Zero(), g_now);
  const Vec7 brake = out.tau - g_now;
  EXPECT_NEAR(brake(1), 0.0, 1e-9);  // stale: no brake (gravity by two model routines)
  // The brake (M v / brake_time over the fresh joints) dissipates: against the motion.
  Vec7 fresh_qd = in.qd;
  fresh_qd(1) = 0.0;
  EXPECT_LT(fresh_qd.dot(brake), 0.0);
}

// A dropout during a motion: the first fresh sample after it is several cycles from the
// last one, which the plausibility check (sensing.hpp) must not take for a glitch.
TYPED_TEST(StaleData, NoGlitchAfterADropoutInMotion) {
  using Stack = TypeParam;
  StaleRig<Stack> rig;
  rig.plant.push.frame = model::Frame::kLink4;
  rig.plant.push.force = model::Vec3(0.0, 40.0, 0.0);
  rig.plant.push.begin = 0.05;
  rig.plant.push.end = 1.0;
  rig.cfg.observer.compensation = false;  // the push moves the arm
  rig.start();
  for (int k = 0; k < 100; ++k) rig.plant.step(rig.ctrl.step(rig.measure(0x7F)).tau, 1e-3);
  ASSERT_GT(rig.plant.qd.cwiseAbs().maxCoeff(), 1e-3);  // moving
  for (const int dropout : {1, 2, 5}) {
    for (int k = 0; k < dropout; ++k)
      rig.plant.step(rig.ctrl.step(rig.measure(0x7F & ~(1u << 3))).tau, 1e-3);
    for (int k = 0; k < 50; ++k) {
      const auto& out = rig.ctrl.step(rig.measure(0x7F));
      EXPECT_FALSE(out.status.has(Flag::kPositionGlitch)) << dropout << " " << k;
      EXPECT_FALSE(out.status.has(Flag::kVelocityGlitch)) << dropout << " " << k;
      EXPECT_EQ(out.mode, Mode::kTasks) << dropout << " " << k;
      rig.plant.step(out.tau, 1e-3);
    }
  }
}

TEST(StaleDataConfig, RangesAreChecked) {
  Controller<CaseIII> c(model::nominal_params());
  auto cfg = default_config<CaseIII>();
  cfg.safety.stale_hold_cycles = -1;
  EXPECT_EQ(c.configure(cfg), Status::kInvalidSafetyLimit);
  cfg.safety.stale_hold_cycles = 11;
  EXPECT_EQ(c.configure(cfg), Status::kInvalidSafetyLimit);
  cfg.safety.stale_hold_cycles = 5;
  cfg.safety.stale_fault_cycles = 5;  // must be longer than the hold
  EXPECT_EQ(c.configure(cfg), Status::kInvalidSafetyLimit);
  cfg.safety.stale_fault_cycles = 6;
  EXPECT_EQ(c.configure(cfg), Status::kOk);
}

}  // namespace
}  // namespace lwrctl::firmware
