// Collision pipeline on the momentum residual (issue 12, firmware part; collision.hpp):
// classification with two levels, the speed margin, impacts and hysteresis; isolation
// and identification on synthetic tau_ext = J_c^T F for every link; the reactions on the
// model plant, latched until clear_collision().
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "controller_rig.hpp"

namespace lwrctl::firmware {
namespace {

using test::Rig;

TEST(CollisionClassify, LevelsSpeedMarginImpactAndHysteresis) {
  const CollisionConfig c{};
  const Vec7 zero = Vec7::Zero();
  Vec7 r = Vec7::Zero();
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone);
  r(1) = c.lower(1) + 0.1;  // between the levels, slowly: a contact
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kContact);
  // The same residual at speed is inside the margin: no alarm.
  const Vec7 fast = Vec7::Constant(1.0);
  EXPECT_EQ(classify(c, r, zero, fast, ContactClass::kNone).contact_class, ContactClass::kNone);
  // Above the upper level: a collision.
  r(1) = c.upper(1) + 0.1;
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class,
            ContactClass::kCollision);
  // Between the levels with a fast rise: an impact, classed as a collision.
  r(1) = c.lower(1) + 0.1;
  Vec7 rate = Vec7::Zero();
  rate(1) = c.impact_rate(1) + 1.0;
  const Classification k = classify(c, r, rate, zero, ContactClass::kNone);
  EXPECT_TRUE(k.impact);
  EXPECT_EQ(k.contact_class, ContactClass::kCollision);
  // Hysteresis: below the level but above release_fraction x level stays a contact if
  // it was one, and is nothing if it was not.
  r(1) = 0.7 * c.lower(1);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kContact).contact_class,
            ContactClass::kContact);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone);
  r(1) = 0.4 * c.lower(1);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kContact).contact_class, ContactClass::kNone);
}

// tau_ext = J_c^T F of a force on link L reaches joints 1..L only: isolation finds L
// (forces chosen with a significant torque on joint L), identification the force and
// the point on the link's segment.
TEST(CollisionIsolation, SyntheticContactOnEveryLink) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  model::update_dynamics(p, ws, ready_pose(), Vec7::Zero());
  const CollisionConfig c{};
  int right = 0, tested = 0;
  for (int link = 1; link <= 7; ++link) {
    const auto i = static_cast<std::size_t>(link - 1);
    // A point 70 % along the link's segment, a force of 40 N across the link.
    const Vec3 s = c.segment_begin[i] + 0.75 * (c.segment_end[i] - c.segment_begin[i]);
    Mat67 J;
    model::point_jacobian(ws, static_cast<model::Frame>(link - 1), s, J);
    // The direction with the largest torque on joint `link`: along J's column for it.
    Vec3 dir = J.block<3, 1>(0, link - 1);
    if (dir.norm() < 1e-6) dir = Vec3::UnitX();  // joint on the point's axis
    const Vec3 F = 40.0 * dir.normalized();
    const Vec7 r = J.topRows<3>().transpose() * F;  // r_det -> -tau_ext = J^T F
    const std::uint8_t found = isolate_link(r, c.lower, c.isolation_fraction);
    ++tested;
    if (found == link) ++right;
    CollisionReport rep;
    identify_contact(c, ws, found, r, rep);
    const Vec3 point = ws.frame[i].R * s + ws.frame[i].p;
    std::printf("link %d: isolated %d, |F - F_true| %.3g N, |p - p_true| %.3g m, residual %.3g\n",
                link, found, (rep.force - F).norm(), (rep.point - point).norm(),
                rep.fit_residual);
    if (found == link && link >= 4) {
      // Enough equations (joints 1..link >= 4 for 3 force components): the force and
      // the sampled point are recovered.
      EXPECT_LT(rep.fit_residual, 1e-6) << link;
      EXPECT_LT((rep.force - F).norm(), 1e-3 * F.norm()) << link;
      EXPECT_LT((rep.point - point).norm(), 1e-6) << link;
    }
  }
  EXPECT_EQ(right, tested);
}

template <class Stack>
struct ImpactRig : Rig<Stack> {
  // A push that rises within `rise` seconds to tau on the plant.
  void run(const Vec7& tau, double rise, int cycles, double* peak_speed = nullptr) {
    for (int k = 0; k < cycles; ++k) {
      const double t = k * Rig<Stack>::kDt;
      this->plant.tau_ext = std::min(1.0, t / rise) * tau;
      const auto& out = this->cycle();
      last_mode = out.mode;
      report = out.collision;
      if (peak_speed) *peak_speed = std::max(*peak_speed, this->plant.qd.cwiseAbs().maxCoeff());
    }
  }
  Mode last_mode = Mode::kNotStarted;
  CollisionReport report{};
};

// An impact-like push of 40 N on link 4 (2 ms rise): detected as a collision within a few
// cycles, link 4 isolated, the reflex latched; after reflex_time the arm holds; only
// clear_collision() returns to the tasks.
TEST(CollisionReaction, ReflexIsLatchedAndHoldsUntilCleared) {
  ImpactRig<CaseIII> rig;
  rig.cfg.collision.enabled = true;
  rig.cfg.collision.reaction = CollisionReaction::kReflex;
  rig.cfg.fallback.enabled = false;
  rig.start();
  rig.run(Vec7::Zero(), 1.0, 100);
  EXPECT_EQ(rig.report.contact_class, ContactClass::kNone);
  const Vec7 push = rig.plant.push_torque(model::Frame::kLink4, Vec3(0.0, 60.0, 0.0));
  int detected_at = -1;
  for (int k = 0; k < 50 && detected_at < 0; ++k) {
    rig.run(push, 0.002, 1);
    if (rig.report.contact_class == ContactClass::kCollision) detected_at = k;
  }
  ASSERT_GE(detected_at, 0);
  std::printf("detected after %d cycles, link %d, force %.3g N (fit residual %.3g)\n",
              detected_at + 1, rig.report.link, rig.report.force.norm(), rig.report.fit_residual);
  EXPECT_LE(detected_at, 10);
  EXPECT_EQ(rig.report.link, 4);
  EXPECT_TRUE(rig.report.reacting);
  rig.run(push, 1e-9, 1);
  EXPECT_EQ(rig.last_mode, Mode::kCollisionReaction);
  rig.plant.tau_ext.setZero();
  rig.run(Vec7::Zero(), 1.0, 1000);  // reflex, then hold
  EXPECT_EQ(rig.last_mode, Mode::kCollisionReaction);
  EXPECT_LT(rig.plant.qd.cwiseAbs().maxCoeff(), 1e-2);  // holding still
  rig.ctrl.clear_collision();
  rig.run(Vec7::Zero(), 1.0, 1);
  EXPECT_EQ(rig.last_mode, Mode::kTasks);
}

// Stop: bounded deceleration from a moving state, then hold.
TEST(CollisionReaction, StopDeceleratesWithinTheBound) {
  ImpactRig<CaseIII> rig;
  rig.cfg.collision.enabled = true;
  rig.cfg.collision.reaction = CollisionReaction::kStop;
  rig.cfg.collision.stop_deceleration = 2.0;
  rig.cfg.fallback.enabled = false;
  rig.start();
  rig.run(Vec7::Zero(), 1.0, 50);
  const Vec7 push = rig.plant.push_torque(model::Frame::kLink4, Vec3(0.0, 60.0, 0.0));
  rig.run(push, 0.002, 30);  // collision, latched stop
  ASSERT_EQ(rig.last_mode, Mode::kCollisionReaction);
  rig.plant.tau_ext.setZero();
  Vec7 qd_prev = rig.plant.qd;
  double worst_decel = 0.0;
  for (int k = 0; k < 1500; ++k) {
    rig.run(Vec7::Zero(), 1.0, 1);
    worst_decel = std::max(worst_decel, ((rig.plant.qd - qd_prev) / 1e-3).cwiseAbs().maxCoeff());
    qd_prev = rig.plant.qd;
  }
  std::printf("stop: largest joint deceleration %.3g rad/s^2 (bound 2), final |qd| %.3g\n",
              worst_decel, rig.plant.qd.cwiseAbs().maxCoeff());
  EXPECT_LT(worst_decel, 2.0 * 1.1);  // the model plant is the controller's model
  EXPECT_LT(rig.plant.qd.cwiseAbs().maxCoeff(), 1e-2);
}

// Continue (the paper's behaviour): reported, the tasks go on.
TEST(CollisionReaction, ContinueReportsAndKeepsTheTasks) {
  ImpactRig<CaseIII> rig;
  rig.cfg.collision.enabled = true;
  rig.cfg.collision.reaction = CollisionReaction::kContinue;
  rig.cfg.fallback.enabled = false;
  rig.start();
  const Vec7 push = rig.plant.push_torque(model::Frame::kLink4, Vec3(0.0, 60.0, 0.0));
  rig.run(push, 0.002, 30);
  EXPECT_EQ(rig.report.contact_class, ContactClass::kCollision);
  EXPECT_FALSE(rig.report.reacting);
  EXPECT_EQ(rig.last_mode, Mode::kTasks);
}

TEST(CollisionConfigRanges, AreChecked) {
  Controller<CaseIII> c(model::nominal_params());
  auto cfg = default_config<CaseIII>();
  cfg.collision.upper(2) = cfg.collision.lower(2);  // upper must be above lower
  EXPECT_EQ(c.configure(cfg), Status::kInvalidGain);
  cfg = default_config<CaseIII>();
  cfg.collision.detection_gain = 5000.0;  // K dt = 5 > 2 (trapezoid)
  EXPECT_EQ(c.configure(cfg), Status::kObserverUnstable);
  cfg = default_config<CaseIII>();
  cfg.collision.hold_damping(6) = 0.01;  // < 4 dt K
  EXPECT_EQ(c.configure(cfg), Status::kGainOutOfRange);
  cfg = default_config<CaseIII>();
  cfg.collision.release_fraction = 1.0;
  EXPECT_EQ(c.configure(cfg), Status::kInvalidGain);
}

}  // namespace
}  // namespace lwrctl::firmware
