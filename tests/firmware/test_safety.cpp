// Safety layer and zero heap. The controllers are the shipped object code of
// lwrctl_firmware (compiled once, as on the board: no test macros in it); the proof that
// step() never allocates is the process-wide counter of lwrctl_test_alloc, which counts
// every heap entry point (malloc & co., operator new; AddressSanitizer's hooks under the
// host-asan preset), so it also sees Eigen's internal std::malloc in code compiled
// without EIGEN_RUNTIME_NO_MALLOC (test_alloc_counter.cpp shows it does). This
// translation unit is still compiled under EIGEN_RUNTIME_NO_MALLOC with Eigen's
// assertions on (-UNDEBUG), which guards what it instantiates itself (the plant, the
// rig, the inline helpers of the firmware headers).
#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "compile this test with EIGEN_RUNTIME_NO_MALLOC"
#endif
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>

#include "alloc_counter.hpp"
#include "controller_rig.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

using test::Rig;
constexpr double kDt = Rig<CaseI>::kDt;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

template <class Stack>
void expect_safe_torque(const Output<Stack>& out, const model::Params& p) {
  ASSERT_TRUE(out.tau.allFinite());
  for (int j = 0; j < 7; ++j) EXPECT_LE(std::abs(out.tau(j)), p.tau_max(j) + 1e-12);
}

template <class T>
class Safety : public ::testing::Test {};
TYPED_TEST_SUITE(Safety, test::PaperCases, test::StackNames);

// Zero heap in step(): every path (tasks, SVD basis, DLS, fallback blends, bad
// inputs, saturation, stale data up to the latched fault and its reset) under the process-wide
// allocation counter (and Eigen's no-malloc assertion for what this file instantiates): no
// allocation, no release.
TYPED_TEST(Safety, StepIsHeapFree) {
  using Stack = TypeParam;
  for (const int variant : {0, 1, 2}) {
    const bool svd = variant == 1;
    Rig<Stack> rig;
    if (svd) rig.cfg.basis.svd_rcond = 0.999999999;  // force the SVD branch
    if (variant == 2) {  // the velocity estimator (sensing.hpp) on the design region's model
      rig.cfg.sensing = SensorModel{};
      rig.cfg.sensing.estimator = true;
    }
    rig.cfg.fallback.tau_ext_limit = Vec7::Constant(15.0);  // the push below engages it
    rig.start();
    const Vec7 push = rig.plant.push_torque(model::Frame::kLink3, Vec3(0.0, 100.0, 0.0));
    Vec7 tau_applied = Vec7::Zero();
    test::AllocationScope scope;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int k = 0; k < 600; ++k) {
      rig.plant.tau_ext = (k > 50 && k < 150) ? push : Vec7::Zero();
      Input in = rig.input();
      if (k == 300) in.q(2) = kNaN;
      if (k == 301) in.dt = -1.0;
      if (k == 302) in.q.setZero();  // singular (stretched) configuration
      // Stale data: hold, safe hold, latched fault (stale_fault_cycles = 20), reset.
      if (k >= 400 && k < 425) in.joints_fresh = 0x3F;
      if (k == 430) rig.ctrl.clear_fault();
      const auto& out = rig.ctrl.step(in);
      ASSERT_TRUE(out.tau.allFinite());
      // The spoiled cycles' torques are not applied (the plant is not where they think).
      if (k < 300 || k > 302) tau_applied = out.tau;
      rig.plant.step(tau_applied, kDt);
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(scope.allocations(), 0u);
    EXPECT_EQ(scope.deallocations(), 0u);
    const auto& last = rig.ctrl.step(rig.input());
    EXPECT_NE(last.mode, Mode::kSafeHold);
    if (svd) {
      EXPECT_TRUE(last.status.has(Flag::kBasisSvd));
    }
  }
}

// Zero heap with the collision pipeline (collision.hpp) enabled: detection, isolation,
// identification every cycle of a contact, each reaction latched, held and cleared.
TYPED_TEST(Safety, CollisionIsHeapFree) {
  using Stack = TypeParam;
  for (const CollisionReaction reaction :
       {CollisionReaction::kContinue, CollisionReaction::kReflex, CollisionReaction::kStop}) {
    Rig<Stack> rig;
    rig.cfg.collision.enabled = true;
    rig.cfg.collision.reaction = reaction;
    rig.cfg.collision.reflex_time = 0.05;
    rig.start();
    const Vec7 push = rig.plant.push_torque(model::Frame::kLink4, Vec3(0.0, 60.0, 0.0));
    test::AllocationScope scope;
    Eigen::internal::set_is_malloc_allowed(false);
    bool collided = false;
    for (int k = 0; k < 500; ++k) {
      rig.plant.tau_ext = (k > 50 && k < 150) ? push : Vec7::Zero();
      if (k == 400) rig.ctrl.clear_collision();
      const auto& out = rig.cycle();
      ASSERT_TRUE(out.tau.allFinite());
      collided = collided || out.collision.contact_class == ContactClass::kCollision;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(scope.allocations(), 0u);
    EXPECT_EQ(scope.deallocations(), 0u);
    EXPECT_TRUE(collided);
  }
}

TYPED_TEST(Safety, BadInputsGiveSafeHold) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  rig.start();
  for (int k = 0; k < 20; ++k) (void)rig.cycle();
  const model::Params p = model::nominal_params();
  model::Workspace ws;
  model::update_dynamics(p, ws, rig.plant.q, rig.plant.qd);
  const Vec7 g_last = ws.g;
  // The brake (config.hpp, SafetyConfig::brake_time): M v / brake_time with the last valid M.
  const Mat7 brake = ws.M / rig.cfg.safety.brake_time;
  (void)rig.ctrl.step(rig.input());  // last valid = current q
  const Vec7 r_before = rig.ctrl.observer().r;

  struct Bad {
    const char* what;
    Flag flag;
    void (*spoil)(Input&);
  };
  const Bad cases[] = {
      {"NaN q", Flag::kInputNonFinite, [](Input& in) { in.q(3) = kNaN; }},
      {"Inf qd", Flag::kInputNonFinite, [](Input& in) { in.qd(0) = kInf; }},
      {"NaN f", Flag::kInputNonFinite, [](Input& in) { in.f_tip(2) = kNaN; }},
      {"NaN dt", Flag::kInputNonFinite, [](Input& in) { in.dt = kNaN; }},
      {"huge q", Flag::kInputOutOfRange, [](Input& in) { in.q(1) = 1e6; }},
      {"huge qd", Flag::kInputOutOfRange, [](Input& in) { in.qd(6) = -1e3; }},
      {"huge f", Flag::kInputOutOfRange, [](Input& in) { in.f_tip(0) = 1e9; }},
      {"zero dt", Flag::kInputOutOfRange, [](Input& in) { in.dt = 0.0; }},
      {"negative dt", Flag::kInputOutOfRange, [](Input& in) { in.dt = -1e-3; }},
      {"huge dt", Flag::kInputOutOfRange, [](Input& in) { in.dt = 10.0; }},
  };
  for (const auto& b : cases) {
    Input in = rig.input();
    b.spoil(in);
    const auto& out = rig.ctrl.step(in);
    SCOPED_TRACE(b.what);
    expect_safe_torque(out, p);
    EXPECT_TRUE(out.status.has(b.flag));
    EXPECT_EQ(out.mode, Mode::kSafeHold);
    // Gravity of the best q (here the last valid one: the plant does not move) plus the
    // brake on the measured velocity, unclipped, if it is finite and inside the guard (issue
    // 8: never on a rejected one); otherwise on the position difference, zero here.
    Vec7 expected = g_last;
    if (in.qd.allFinite() && velocity_in_guard(p, rig.cfg.safety, in.qd))
      expected -= brake * in.qd;  // small here: not scaled down by the torque limits
    EXPECT_LT((out.tau - expected).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((rig.ctrl.observer().r - r_before).norm(), 1e-15);  // observer frozen
  }
  // A valid input afterwards resumes the tasks.
  const auto& out = rig.ctrl.step(rig.input());
  EXPECT_EQ(out.mode, Mode::kTasks);
  EXPECT_EQ(out.status.bits & (static_cast<std::uint32_t>(Flag::kInputNonFinite) |
                               static_cast<std::uint32_t>(Flag::kInputOutOfRange)),
            0u);
}

TYPED_TEST(Safety, SingularConfigurationIsDampedAndFinite) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  // The input jumps to another configuration: not a successive measurement, so without
  // the plausibility check (it would take the jump for a glitch).
  rig.cfg.sensing.plausibility = false;
  rig.start();
  const model::Params p = model::nominal_params();
  // Stretched arm (all joints 0): the tool tip and the wrist lie on the joint-1 axis,
  // the position rows lose rank.
  Input in = rig.input();
  in.q.setZero();
  in.q(5) = 1e-9;
  const auto& out = rig.ctrl.step(in);
  expect_safe_torque(out, p);
  EXPECT_TRUE(out.status.has(Flag::kSingular));
  double smin = 1e9;
  for (double s : out.singularity_measure) smin = std::min(smin, s);
  EXPECT_LT(smin, rig.cfg.dls.threshold);
  // Starting there is refused.
  Controller<Stack> c2(p);
  ASSERT_EQ(c2.configure(rig.cfg), Status::kOk);
  EXPECT_EQ(c2.start(in.q, Vec7::Zero(), Vec3::Zero()), Status::kSingularStart);
}

TYPED_TEST(Safety, SaturationIsReported) {
  using Stack = TypeParam;
  Rig<Stack> rig;
  // The largest accepted position gain (limits::kMaxPoleTimesDt) and a target offset
  // far beyond what the arm can reach in one cycle.
  for (auto& t : rig.cfg.tasks) {
    if (t.gains.kp.maxCoeff() > 0.0) t.gains.kp = Vec3::Constant(0.99e4);
    t.target.x_d += Vec3(0.2, -0.2, 0.2);
  }
  rig.start();
  const auto& out = rig.cycle();
  const model::Params p = model::nominal_params();
  expect_safe_torque(out, p);
  EXPECT_TRUE(out.status.has(Flag::kTorqueSaturated));
  EXPECT_NE(out.status.saturated_joints, 0);
  for (int j = 0; j < 7; ++j) {
    const bool clipped = (out.status.saturated_joints >> j) & 1u;
    EXPECT_EQ(clipped, std::abs(out.tau_command(j)) > p.tau_max(j)) << j;
    if (clipped) {
      EXPECT_DOUBLE_EQ(std::abs(out.tau(j)), p.tau_max(j));
    }
  }
}

// A refused configure() changes nothing: the running controller goes on with the torque of
// a twin that was never asked (before, the refusal reset it to "not started": zero torque
// on a torque-controlled arm), and an accepted one then resets it as documented.
TYPED_TEST(Safety, RefusedReconfigurationKeepsTheRunningController) {
  using Stack = TypeParam;
  Rig<Stack> rig, twin;
  rig.cfg.tasks[0].target.x_d += Vec3(0.01, -0.01, 0.0);  // a motion, not a rest
  twin.cfg = rig.cfg;
  rig.start();
  twin.start();
  for (int k = 0; k < 50; ++k) {
    (void)rig.cycle();
    (void)twin.cycle();
  }
  auto bad = rig.cfg;
  bad.fallback.damping(6) = 0.0;  // below 4 dt x stiffness: kGainOutOfRange
  bad.tasks[0].gains.kd(0) = 1e6;
  ASSERT_NE(rig.ctrl.configure(bad), Status::kOk);
  EXPECT_TRUE(rig.ctrl.started());
  for (int k = 0; k < 50; ++k) {
    const auto& a = rig.cycle();
    const auto& b = twin.cycle();
    ASSERT_EQ(a.mode, Mode::kTasks) << k;
    ASSERT_EQ(a.tau, b.tau) << k;
  }
  EXPECT_EQ(rig.ctrl.config().tasks[0].gains.kd, rig.cfg.tasks[0].gains.kd);
  // Accepted: reconfigured and not started (start() again).
  ASSERT_EQ(rig.ctrl.configure(rig.cfg), Status::kOk);
  EXPECT_FALSE(rig.ctrl.started());
  EXPECT_EQ(rig.ctrl.step(rig.input()).mode, Mode::kNotStarted);
}

TEST(SafetyConfig, ValidationAndNullSpaceBound) {
  const model::Params p = model::nominal_params();
  Controller<CaseIII> c(p);
  auto cfg = default_config<CaseIII>();
  // Not configured: step gives zero torque and kNotStarted.
  const auto& o = c.step(Input{});
  EXPECT_TRUE(o.status.has(Flag::kNotStarted));
  EXPECT_EQ(o.tau.norm(), 0.0);
  EXPECT_EQ(c.start(cfg.null_space.q_d, Vec7::Zero(), Vec3::Zero()), Status::kNotConfigured);

  auto bad = cfg;
  bad.tasks[0].gains.kp(0) = -1.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.basis.ott_columns[0] = 0x07;  // joints 1-3: right count, accepted (and singular)
  EXPECT_EQ(c.configure(bad), Status::kOk);
  bad.basis.ott_columns[0] = 0x0F;  // 4 columns for a 3-row level
  EXPECT_EQ(c.configure(bad), Status::kInvalidPartition);
  bad = cfg;
  bad.observer.gain(2) = 0.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.tasks[0].target.x_d(1) = kNaN;
  EXPECT_EQ(c.configure(bad), Status::kInvalidTarget);
  Controller<CaseII> c2(p);
  auto cfg2 = default_config<CaseII>();
  cfg2.tasks[0].target.R_d(0, 0) = 2.0;  // not a rotation
  EXPECT_EQ(c2.configure(cfg2), Status::kInvalidTarget);

  // Joint 7's null-space inertia is tiny: a damping of 6 (30x the default) is accepted
  // and shaped in every cycle (next test); too little damping per stiffness is refused.
  bad = cfg;
  bad.null_space.damping(6) = 6.0;
  ASSERT_EQ(c.configure(bad), Status::kOk);
  EXPECT_EQ(c.start(cfg.null_space.q_d, Vec7::Zero(), Vec3::Zero()), Status::kOk);
  bad.null_space.stiffness(6) = 2000.0;  // needs damping >= 4 dt K = 8
  EXPECT_EQ(c.configure(bad), Status::kGainOutOfRange);
}

// Gains far beyond what joint 7's null-space inertia carries at 1 kHz (D7 = 6, K7 = 1000;
// unshaped b = D dt / m = 25, k = K dt^2 / m = 4: divergent within a few cycles), with
// the torque applied two cycles late: the shaping keeps the mode stable and damped.
TEST(SafetyConfig, NullSpaceGainsAreShapedForTheDelayedLoop) {
  Rig<CaseIII> rig;
  rig.cfg.null_space.damping(6) = 6.0;
  rig.cfg.null_space.stiffness(6) = 1000.0;
  rig.cfg.fallback.enabled = false;
  rig.start();
  rig.plant.qd(6) = 0.5;
  // Torque of cycles k, k-1, k-2; before the first cycle's torque arrives the drives hold
  // gravity (every cycle measures the plant as it is: successive samples).
  model::Workspace ws{};
  model::update_dynamics(model::nominal_params(), ws, rig.plant.q, Vec7::Zero());
  std::array<Vec7, 3> queue{ws.g, ws.g, ws.g};
  double max_qd7 = 0.0;
  double scale = 1.0;
  for (int k = 0; k < 3000; ++k) {
    const auto& out = rig.ctrl.step(rig.input());
    scale = out.null_space_gain_scale;
    queue = {out.tau, queue[0], queue[1]};
    rig.plant.step(queue[2], Rig<CaseIII>::kDt);
    if (k > 100) max_qd7 = std::max(max_qd7, std::abs(rig.plant.qd(6)));
    ASSERT_NE(out.mode, Mode::kSafeHold) << k;
  }
  std::printf("D7 = 6, K7 = 1000, 2 cycles late: gain scale %.3g, |qd7| after 0.1 s <= %.3g\n",
              scale, max_qd7);
  EXPECT_LT(scale, 0.1);
  EXPECT_LT(max_qd7, 0.1);
  EXPECT_LT(std::abs(rig.plant.qd(6)), 1e-4);
}

TEST(SafetyMonitoring, JointAndVelocityLimitsFlagged) {
  Rig<CaseIII> rig;
  // The readings below jump: without the plausibility check, which would replace them
  // (monitoring reports the values the cycle uses).
  rig.cfg.sensing.plausibility = false;
  rig.start();
  const model::Params p = model::nominal_params();
  Input in = rig.input();
  in.q(0) = p.q_max(0) - 0.01;
  in.qd(4) = 1.2 * p.qd_max(4);
  const auto& out = rig.ctrl.step(in);
  EXPECT_TRUE(out.status.has(Flag::kJointLimit));
  EXPECT_TRUE(out.status.has(Flag::kVelocityLimit));
  EXPECT_EQ(out.status.limit_joints, 0x01);
  EXPECT_EQ(out.status.velocity_joints, 0x10);
  expect_safe_torque(out, p);
}

// Section 5.4: a large external torque suspends the tasks (joint impedance), with
// hysteresis, and the tasks are blended back smoothly when it is gone.
TEST(SafetyFallback, EngagesHoldsAndBlendsBack) {
  Rig<CaseIII> rig;
  rig.cfg.fallback.tau_ext_limit = Vec7::Constant(15.0);
  rig.start();
  const Vec7 push = rig.plant.push_torque(model::Frame::kLink3, Vec3(0.0, 100.0, 0.0));
  ASSERT_GT(push.cwiseAbs().maxCoeff(), rig.cfg.fallback.tau_ext_limit.maxCoeff());
  bool reached_impedance = false;
  double t_engaged = -1, t_back = -1;
  double max_jump_back = 0.0;
  Vec7 tau_prev = Vec7::Zero();
  Mode prev_mode = Mode::kTasks;
  for (int k = 0; k < 3500; ++k) {
    const double t = k * kDt;
    rig.plant.tau_ext = (t >= 0.1 && t < 0.6) ? push : Vec7::Zero();
    const auto& out = rig.cycle();
    ASSERT_TRUE(out.tau.allFinite());
    if (out.mode == Mode::kImpedance) reached_impedance = true;
    if (t_engaged < 0 && out.status.has(Flag::kFallback)) t_engaged = t;
    if (out.mode == Mode::kToTasks && k > 0) {
      max_jump_back = std::max(max_jump_back, (out.tau - tau_prev).cwiseAbs().maxCoeff());
    }
    if (prev_mode != Mode::kTasks && out.mode == Mode::kTasks) t_back = t;
    prev_mode = out.mode;
    tau_prev = out.tau;
  }
  std::printf(
      "fallback engaged at %.3f s, tasks back at %.3f s, max torque step while "
      "blending back %.3f N m\n",
      t_engaged, t_back, max_jump_back);
  EXPECT_TRUE(reached_impedance);
  EXPECT_GT(t_engaged, 0.1);
  EXPECT_LT(t_engaged, 0.2);
  // Released only after the estimate stayed below exit_fraction for hold_time and the
  // blend-out ran: not before 0.6 s + hold + blend.
  EXPECT_GT(t_back, 0.6 + rig.cfg.fallback.hold_time + rig.cfg.fallback.blend_out_time - 0.05);
  EXPECT_LT(max_jump_back, 1.0);  // smooth: < 1 N m per cycle
  const auto& out = rig.ctrl.step(rig.input());
  EXPECT_EQ(out.mode, Mode::kTasks);
  double e = 0.0;
  for (const auto& te : out.task_error) e = std::max(e, te.cwiseAbs().maxCoeff());
  EXPECT_LT(e, 1e-3);  // tasks recovered
}

TEST(SafetyFallback, HysteresisKeepsImpedanceBetweenThresholds) {
  FallbackConfig c;
  FallbackState f;
  const Vec7 q = Vec7::Zero();
  Vec7 high = Vec7::Zero(), mid = Vec7::Zero();
  high(1) = 1.5 * c.tau_ext_limit(1);
  mid(1) = 0.5 * (1.0 + c.exit_fraction) * c.tau_ext_limit(1);
  EXPECT_TRUE(fallback_update(c, f, high, q, kDt));
  for (int k = 0; k < 5000; ++k) EXPECT_FALSE(fallback_update(c, f, mid, q, kDt));
  EXPECT_TRUE(f.engaged);
  EXPECT_DOUBLE_EQ(f.blend, 1.0);
  for (int k = 0; k < 5000; ++k) (void)fallback_update(c, f, Vec7::Zero(), q, kDt);
  EXPECT_FALSE(f.engaged);
  EXPECT_DOUBLE_EQ(f.blend, 0.0);
}

}  // namespace
}  // namespace lwrctl::firmware
