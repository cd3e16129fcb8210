// configure(), set_targets() and start() refuse every setting that cannot give a stable,
// guarded loop, with a status naming the reason (issue 8, section 2; the ranges and
// their reasoning are in firmware/include/lwrctl/firmware/config.hpp, namespace limits,
// and docs/controller.md, "Accepted configuration").
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>

#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::firmware {
namespace {

constexpr double kHuge = 1e308;

template <class Stack>
Status configure_with(void (*edit)(Config<Stack>&)) {
  Controller<Stack> c(model::nominal_params());
  Config<Stack> cfg = default_config<Stack>();
  edit(cfg);
  return c.configure(cfg);
}

TEST(ConfigRanges, DefaultsOfEveryCaseAreAccepted) {
  const model::Params p = model::nominal_params();
  Controller<CaseI> c1(p);
  Controller<CaseII> c2(p);
  Controller<CaseIII> c3(p);
  const auto d1 = default_config<CaseI>();
  const auto d2 = default_config<CaseII>();
  const auto d3 = default_config<CaseIII>();
  ASSERT_EQ(c1.configure(d1), Status::kOk);
  ASSERT_EQ(c2.configure(d2), Status::kOk);
  ASSERT_EQ(c3.configure(d3), Status::kOk);
  EXPECT_EQ(c1.start(d1.null_space.q_d, Vec7::Zero(), Vec3::Zero()), Status::kOk);
  EXPECT_EQ(c2.start(d2.null_space.q_d, Vec7::Zero(), Vec3::Zero()), Status::kOk);
  EXPECT_EQ(c3.start(d3.null_space.q_d, Vec7::Zero(), Vec3::Zero()), Status::kOk);
}

TEST(ConfigRanges, ObserverGainAgainstTheDiscretePole) {
  // Euler: pole 1 - K dt must stay in [0, 1): K dt <= 1 at dt = 1 ms.
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.observer.discretization = ObserverDiscretization::kEuler;
              c.observer.gain = Vec7::Constant(999.0);
            }),
            Status::kOk);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.observer.discretization = ObserverDiscretization::kEuler;
              c.observer.gain(3) = 1001.0;
            }),
            Status::kObserverUnstable);
  // The finding of issue 8: Euler with K dt = 2 was accepted and r reached 3.7e4 N m.
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.observer.discretization = ObserverDiscretization::kEuler;
              c.observer.gain = Vec7::Constant(2000.0);
            }),
            Status::kObserverUnstable);
  // Trapezoid: pole (1 - K dt/2)/(1 + K dt/2) >= 0 up to K dt = 2.
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.observer.gain(0) = 1999.0; }),
            Status::kOk);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.observer.gain(0) = 2001.0; }),
            Status::kObserverUnstable);
}

TEST(ConfigRanges, EulerBeyondTheBoundReallyDiverges) {
  // Why the bound: the Euler residual with K dt = 2.5 grows by |1 - K dt| = 1.5 per
  // cycle under a constant external torque.
  ObserverConfig cfg;
  cfg.discretization = ObserverDiscretization::kEuler;
  cfg.gain = Vec7::Constant(2500.0);
  MomentumObserver o;
  observer_start(o, Mat7::Identity(), Vec7::Zero());
  Vec7 p = Vec7::Zero();
  const Vec7 tau_ext = Vec7::Constant(1.0);
  for (int k = 0; k < 40; ++k) {
    p -= tau_ext * 1e-3;  // dp/dt = -tau_ext with tau = b = 0
    observer_update(cfg, o, p, Vec7::Zero(), Vec7::Zero(), 1e-3);
  }
  EXPECT_GT(o.r.cwiseAbs().maxCoeff(), 1e4);
}

TEST(ConfigRanges, TaskGainsAgainstTheSamplingRate) {
  // sqrt(kp) dt <= 0.1 and kd dt <= 0.2 at dt = 1 ms: kp <= 1e4, kd <= 200.
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[0].gains.kp(1) = 0.99e4; }),
            Status::kOk);
  EXPECT_EQ(
      configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[0].gains.kp(1) = 1.001e4; }),
      Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[1].gains.kd(0) = 201.0; }),
            Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[0].gains.kp(0) = kHuge; }),
            Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseII>([](Config<CaseII>& c) { c.tasks[0].gains.kd(2) = kHuge; }),
            Status::kGainOutOfRange);
  // Force task: kf_p f_max and kf_i * integral limit bounded by 1000 m/s^2.
  EXPECT_EQ(configure_with<CaseI>([](Config<CaseI>& c) { c.tasks[0].gains.kf_p = kHuge; }),
            Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseI>([](Config<CaseI>& c) { c.tasks[0].gains.kf_p = 2.5; }),
            Status::kGainOutOfRange);  // 2.5 * 500 N > 1000 m/s^2
  EXPECT_EQ(configure_with<CaseI>([](Config<CaseI>& c) { c.tasks[0].gains.kf_d = 250.0; }),
            Status::kGainOutOfRange);
  // A gain of another kind's field is unused and only needs to be finite and >= 0.
  EXPECT_EQ(configure_with<CaseI>([](Config<CaseI>& c) { c.tasks[1].gains.kf_p = 1e6; }),
            Status::kOk);
  // Negative or non-finite stays kInvalidGain.
  EXPECT_EQ(configure_with<CaseI>([](Config<CaseI>& c) { c.tasks[1].gains.kd(0) = -1.0; }),
            Status::kInvalidGain);
}

TEST(ConfigRanges, TargetsOutsideTheWorkspaceOrLimits) {
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[0].target.x_d(0) = kHuge; }),
            Status::kTargetOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[0].target.x_d(2) = 1.6; }),
            Status::kTargetOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.tasks[1].target.xd_d(1) = 6.0; }),
            Status::kTargetOutOfRange);
  EXPECT_EQ(configure_with<CaseI>([](Config<CaseI>& c) { c.tasks[0].target.f_d = -501.0; }),
            Status::kTargetOutOfRange);  // beyond f_max = 500 N
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.null_space.q_d(3) = kHuge; }),
            Status::kTargetOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.null_space.q_d(1) = model::nominal_params().q_max(1) + 0.01;
            }),
            Status::kTargetOutOfRange);

  Controller<CaseIII> c(model::nominal_params());
  ASSERT_EQ(c.configure(default_config<CaseIII>()), Status::kOk);
  Vec7 q = default_config<CaseIII>().null_space.q_d;
  q(0) = -4.0;
  EXPECT_EQ(c.set_null_space_target(q), Status::kTargetOutOfRange);
}

TEST(ConfigRanges, RotationTargetsAreCheckedInEveryStack) {
  // Case III has no orientation task: an R_d of 2 I or a reflection is still refused.
  Controller<CaseIII> c(model::nominal_params());
  const auto cfg = default_config<CaseIII>();
  ASSERT_EQ(c.configure(cfg), Status::kOk);
  std::array<TaskTarget, 2> t{cfg.tasks[0].target, cfg.tasks[1].target};
  t[0].R_d = 2.0 * Mat3::Identity();
  EXPECT_EQ(c.set_targets(t), Status::kInvalidTarget);
  t[0].R_d = Vec3(1.0, 1.0, -1.0).asDiagonal();  // orthogonal, determinant -1
  EXPECT_EQ(c.set_targets(t), Status::kInvalidTarget);
  t[0].R_d.setIdentity();
  EXPECT_EQ(c.set_targets(t), Status::kOk);
  t[1].x_d(0) = kHuge;
  EXPECT_EQ(c.set_targets(t), Status::kTargetOutOfRange);
}

TEST(ConfigRanges, SafetyLimitsThatSwitchTheGuardOff) {
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.safety.dt_max = 1e9;
              c.safety.q_invalid_margin = kHuge;
            }),
            Status::kInvalidSafetyLimit);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.safety.q_invalid_margin = 0.6; }),
            Status::kInvalidSafetyLimit);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.safety.qd_invalid_factor = 11.0; }),
            Status::kInvalidSafetyLimit);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.safety.f_max = 1e5; }),
            Status::kInvalidSafetyLimit);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.safety.dt_max = 5e-4; }),
            Status::kInvalidSafetyLimit);  // below the nominal cycle time
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.fallback.tau_ext_limit(2) = 2000.0;
            }),
            Status::kInvalidSafetyLimit);
}

// The joint-space loops (null space, fallback) are shaped in every cycle; configure()
// refuses what shaping cannot mend: too little damping for the stiffness (the delayed
// loop needs d >= 4 dt k, config.hpp limits) and values beyond the physical ranges.
TEST(ConfigRanges, JointSpaceGainsNeedDampingForTheDelayedLoop) {
  using limits::kMinDampingPerStiffness;
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.null_space.stiffness(6) = 1e3; }),
            Status::kGainOutOfRange);  // 0.2 < 4 ms x 1000
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.null_space.stiffness(6) = 1e3;
              c.null_space.damping(6) = kMinDampingPerStiffness * 1e-3 * 1e3;
            }),
            Status::kOk);  // on the bound
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.null_space.stiffness(0) = 2e4; }),
            Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.null_space.damping(0) = 2e3; }),
            Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.fallback.damping(6) = 0.1; }),
            Status::kGainOutOfRange);  // 0.1 < 4 ms x 50
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) { c.fallback.damping(6) = 5.0; }),
            Status::kOk);  // shaped on joint 7's inertia
  // Task loops: the same ratio on kd / kp (defaults 50 >= 4 ms x 625).
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.tasks[0].gains.kp(0) = 5000.0;
              c.tasks[0].gains.kd(0) = 10.0;
            }),
            Status::kGainOutOfRange);
  EXPECT_EQ(configure_with<CaseIII>([](Config<CaseIII>& c) {
              c.tasks[0].gains.kp(0) = 5000.0;
              c.tasks[0].gains.kd(0) = 20.0;
            }),
            Status::kOk);
}

TEST(ConfigRanges, EveryStatusHasItsOwnName) {
  std::set<std::string> names;
  for (int s = 0; s <= static_cast<int>(Status::kInvalidSafetyLimit); ++s) {
    const std::string n = status_name(static_cast<Status>(s));
    EXPECT_NE(n, "unknown status") << s;
    names.insert(n);
  }
  EXPECT_EQ(names.size(), static_cast<std::size_t>(Status::kInvalidSafetyLimit) + 1);
}

}  // namespace
}  // namespace lwrctl::firmware
