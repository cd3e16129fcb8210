// Collision pipeline on the momentum residual (issue 12, firmware part; collision.hpp):
// classification with two levels, the impact level, the speed margin and hysteresis;
// isolation and identification on synthetic tau_ext = -J_c^T F for every link; each
// reaction's torque against its formula on the residuals the controller reports; the
// whole pipeline on the model plant (impact vs. slow push), latched until
// clear_collision(). The zero-heap proof is in test_safety.cpp (CollisionIsHeapFree).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "controller_rig.hpp"

namespace lwrctl::firmware {
namespace {

using test::Rig;

TEST(CollisionClassify, LevelsSpeedMarginImpactAndHysteresis) {
  const CollisionConfig c{};
  const Vec7 zero = Vec7::Zero();
  Vec7 r = Vec7::Zero();
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone);
  for (int j = 0; j < 7; ++j) {
    r.setZero();
    r(j) = c.lower(j) * 1.01;  // between the levels, no fast part: a contact
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class,
              ContactClass::kContact)
        << j;
    r(j) = -c.lower(j) * 0.99;  // just below (either sign): nothing
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone)
        << j;
    r(j) = -c.upper(j) * 1.01;  // above the upper level: a collision
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class,
              ContactClass::kCollision)
        << j;
    r(j) = c.upper(j) * 0.99;
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class,
              ContactClass::kContact)
        << j;
    // The band-passed residual over its level: an impact, a collision even with a small
    // r_det; just below it, nothing.
    Vec7 hp = Vec7::Zero();
    hp(j) = c.impact(j) * 1.01;
    const Classification k = classify(c, zero, hp, zero, ContactClass::kNone);
    EXPECT_TRUE(k.impact) << j;
    EXPECT_EQ(k.contact_class, ContactClass::kCollision) << j;
    hp(j) = -c.impact(j) * 0.99;
    EXPECT_FALSE(classify(c, zero, hp, zero, ContactClass::kNone).impact) << j;
  }
  // The speed margin raises every level: the same residuals at speed are no alarm.
  r.setZero();
  r(1) = c.lower(1) + 0.9 * c.speed_margin(1);
  Vec7 qd = Vec7::Zero();
  EXPECT_EQ(classify(c, r, zero, qd, ContactClass::kNone).contact_class, ContactClass::kContact);
  qd(1) = -1.0;
  EXPECT_EQ(classify(c, r, zero, qd, ContactClass::kNone).contact_class, ContactClass::kNone);
  Vec7 hp = Vec7::Zero();
  hp(1) = c.impact(1) + 0.9 * c.speed_margin(1);
  EXPECT_EQ(classify(c, zero, hp, qd, ContactClass::kNone).contact_class, ContactClass::kNone);
  qd(1) = 0.0;
  EXPECT_EQ(classify(c, zero, hp, qd, ContactClass::kNone).contact_class,
            ContactClass::kCollision);
  // Hysteresis: below the level but above release_fraction x level stays a contact if a
  // class was set, and is nothing if not; below release_fraction it ends.
  r.setZero();
  r(3) = 0.7 * c.lower(3);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kContact).contact_class,
            ContactClass::kContact);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kCollision).contact_class,
            ContactClass::kContact);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone);
  r(3) = 0.4 * c.lower(3);
  EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kContact).contact_class, ContactClass::kNone);
  hp.setZero();
  hp(3) = 0.7 * c.impact(3);  // the impact level has the same hysteresis
  EXPECT_EQ(classify(c, zero, hp, zero, ContactClass::kCollision).contact_class,
            ContactClass::kContact);
  hp(3) = 0.4 * c.impact(3);
  EXPECT_EQ(classify(c, zero, hp, zero, ContactClass::kCollision).contact_class,
            ContactClass::kNone);
}

// A point on the surface of link `link` (radius 0.04 m off the identification segment,
// across it) in its DH frame.
Vec3 surface_point(const CollisionConfig& c, int link, double t, double angle) {
  const auto i = static_cast<std::size_t>(link - 1);
  const Vec3 s = c.segment_begin[i] + t * (c.segment_end[i] - c.segment_begin[i]);
  Vec3 axis = c.segment_end[i] - c.segment_begin[i];
  if (axis.norm() < 1e-9) axis = Vec3::UnitZ();
  axis.normalize();
  const Vec3 u = axis.unitOrthogonal(), v = axis.cross(u);
  return s + 0.04 * (std::cos(angle) * u + std::sin(angle) * v);
}

// tau_ext = -J_c^T F of a 20 N force on link L reaches joints 1..L only (r -> J_c^T F).
// On every link, at several poses and surface points: a force with the largest torque on
// joint L (along J's column of joint L) is isolated at L; a force in a random direction
// is never isolated distally, and at L whenever its torque on joint L is clearly above
// the isolation threshold (twice; below, the rule's stated ambiguity: proximal).
TEST(CollisionIsolation, SyntheticContactOnEveryLinkAndPose) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  const CollisionConfig c{};
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int exact = 0, random_clear = 0, random_total = 0, levered = 0;
  for (int pose = 0; pose < 5; ++pose) {
    Vec7 q = ready_pose();
    if (pose > 0)
      for (int j = 0; j < 7; ++j) q(j) += 0.8 * u(rng);
    model::update_kinematics(p, ws, q);
    for (int link = 1; link <= 7; ++link) {
      for (int n = 0; n < 8; ++n) {
        const Vec3 s = surface_point(c, link, 0.5 + 0.5 * u(rng), std::numbers::pi * u(rng));
        Mat67 J;
        model::point_jacobian(ws, static_cast<model::Frame>(link - 1), s, J);
        const Vec3 col = J.block<3, 1>(0, link - 1);
        if (col.norm() < 0.03) continue;  // near joint L's axis: no lever to test with
        ++levered;
        for (const bool random : {false, true}) {
          const Vec3 F = 20.0 * (random ? Vec3(u(rng), u(rng), u(rng)) : col).normalized();
          const Vec7 e = J.topRows<3>().transpose() * F;
          for (int j = link; j < 7; ++j) ASSERT_NEAR(e(j), 0.0, 1e-12);  // the structure
          const std::uint8_t found = isolate_link(e, c.isolation_level, c.isolation_fraction);
          const double threshold = c.isolation_level(link - 1) +
                                   c.isolation_fraction * e.cwiseAbs().maxCoeff();
          EXPECT_LE(found, link) << "never distal";
          if (!random) {
            EXPECT_EQ(found, link) << "pose " << pose << " link " << link << " e "
                                   << e.transpose();
            exact += found == link;
          } else {
            ++random_total;
            if (std::abs(e(link - 1)) > 2.0 * threshold) {
              EXPECT_EQ(found, link) << "pose " << pose << " link " << link;
              ++random_clear;
            }
          }
        }
      }
    }
  }
  std::printf("isolated exactly: %d / %d (largest torque on joint L); random directions with "
              "a clear torque on joint L: %d / %d\n",
              exact, levered, random_clear, random_total);
  EXPECT_GT(levered, 5 * 7 * 8 * 3 / 4);
  EXPECT_EQ(exact, levered);
  EXPECT_GT(random_clear, random_total / 3);  // the check above is not vacuous
}

// The stated ambiguous case: a force whose line passes through joint 4's axis leaves it
// without torque; the link found is proximal (3), never distal.
TEST(CollisionIsolation, ForceThroughTheJointAxisIsIsolatedProximally) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  model::update_kinematics(p, ws, ready_pose());
  const CollisionConfig c{};
  const Vec3 s(0, 0, 0.15);  // on link 4's axis, 0.15 m from the elbow
  Mat67 J;
  model::point_jacobian(ws, model::Frame::kLink4, s, J);
  const Vec3 pw = ws.frame[3].R * s + ws.frame[3].p;
  const Vec3 F = 20.0 * (pw - ws.frame[2].p).normalized();  // along the line to joint 4's axis
  const Vec7 e = J.topRows<3>().transpose() * F;
  EXPECT_NEAR(e(3), 0.0, 1e-12);
  const std::uint8_t found = isolate_link(e, c.isolation_level, c.isolation_fraction);
  EXPECT_GE(found, 1);
  EXPECT_LT(found, 4);
}

// Identification on the isolated link: with joints 1..L >= 4 (as many equations as the
// force's 3 components and more), a force at one of the sampled points is recovered
// exactly with a zero fit residual; a point off the segment leaves a residual.
TEST(CollisionIdentification, RecoversForceAndPointOnTheSegment) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  const CollisionConfig c{};
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int pose = 0; pose < 3; ++pose) {
    Vec7 q = ready_pose();
    if (pose > 0)
      for (int j = 0; j < 7; ++j) q(j) += 0.6 * u(rng);
    model::update_kinematics(p, ws, q);
    for (int link : {4, 5, 7}) {
      const auto i = static_cast<std::size_t>(link - 1);
      const Vec3 s = c.segment_begin[i] + 0.75 * (c.segment_end[i] - c.segment_begin[i]);
      Mat67 J;
      model::point_jacobian(ws, static_cast<model::Frame>(link - 1), s, J);
      const Vec3 F = 30.0 * Vec3(u(rng), u(rng), u(rng)).normalized();
      const Vec7 e = J.topRows<3>().transpose() * F;
      CollisionReport rep;
      identify_contact(c, ws, link, e, rep);
      const Vec3 point = ws.frame[i].R * s + ws.frame[i].p;
      EXPECT_LT(rep.fit_residual, 1e-6) << link;
      EXPECT_LT((rep.force - F).norm(), 1e-3 * F.norm()) << link;
      EXPECT_LT((rep.point - point).norm(), 1e-6) << link;
    }
  }
  // Off the segment (a surface point of link 4): the best sampled point leaves a fit
  // residual, and the force is still close (the lever changes little).
  model::update_kinematics(p, ws, ready_pose());
  const Vec3 s = surface_point(c, 4, 0.6, 0.3);
  Mat67 J;
  model::point_jacobian(ws, model::Frame::kLink4, s, J);
  const Vec3 F(0.0, 25.0, 5.0);
  CollisionReport rep;
  identify_contact(c, ws, 4, J.topRows<3>().transpose() * F, rep);
  std::printf("surface point of link 4: |F - F_true| %.3g N of %.3g, fit residual %.3g N m\n",
              (rep.force - F).norm(), F.norm(), rep.fit_residual);
  EXPECT_GT(rep.fit_residual, 1e-3);
  EXPECT_LT((rep.force - F).norm(), 0.5 * F.norm());
}

// tau_ext = -J_c^T F of a force F (base frame) at `point` (DH frame of `frame`) on the
// plant's current pose.
Vec7 push_at(test::Plant& plant, model::Frame frame, const Vec3& point, const Vec3& F) {
  model::Workspace ws{};
  model::update_kinematics(plant.params, ws, plant.q);
  Mat67 J;
  model::point_jacobian(ws, frame, point, J);
  return -J.topRows<3>().transpose() * F;
}
// On link 4, 0.15 m from the elbow along the forearm (off joint 4's axis).
const Vec3 kOnLink4(0.0, 0.0, 0.15);
// The unit direction with the largest torque on joint 4 from kOnLink4 at the start pose.
Vec3 across_link4() {
  model::Workspace ws{};
  model::update_kinematics(model::nominal_params(), ws, ready_pose());
  Mat67 J;
  model::point_jacobian(ws, model::Frame::kLink4, kOnLink4, J);
  return J.block<3, 1>(0, 3).normalized();
}

template <class Stack>
struct ImpactRig : Rig<Stack> {
  // tau_ext on the plant: `tau` reached with a cosine ramp of `rise` seconds from the
  // time of the first call after set_push(); the ramp continues across calls.
  void set_push(const Vec7& tau, double rise) {
    push = tau;
    push_rise = rise;
    push_t0 = this->plant.time;
  }
  void run(int cycles) {
    for (int k = 0; k < cycles; ++k) {
      const double s = std::clamp((this->plant.time - push_t0) / push_rise, 0.0, 1.0);
      this->plant.tau_ext = (0.5 - 0.5 * std::cos(std::numbers::pi * s)) * push;
      const Input in = this->input();
      prev = out;
      out = this->ctrl.step(in);
      last_in = in;
      this->plant.step(out.tau, Rig<Stack>::kDt);
      if (out.collision.contact_class == ContactClass::kCollision && first_collision < 0)
        first_collision = cycle_count;
      if (out.collision.contact_class != ContactClass::kNone && first_class < 0)
        first_class = cycle_count;
      ++cycle_count;
    }
  }
  Vec7 push = Vec7::Zero();
  double push_rise = 1.0, push_t0 = 0.0;
  Output<Stack> out{}, prev{};
  Input last_in{};
  long cycle_count = 0, first_collision = -1, first_class = -1;
};

// A 20 N impact on link 4 (1 ms rise) at the start pose: a collision within 5 ms, link 4
// isolated, the force identified; the same force pushed slowly (0.3 s ramp, the paper's
// pushes) is a contact, never a collision; without the pipeline nothing is reported.
TEST(CollisionDetection, ImpactIsACollisionSlowPushIsAContact) {
  for (const bool slow : {false, true}) {
    ImpactRig<CaseIII> rig;
    rig.cfg.collision.enabled = true;
    rig.cfg.collision.reaction = CollisionReaction::kContinue;
    rig.cfg.fallback.enabled = false;
    rig.start();
    rig.run(200);
    EXPECT_EQ(rig.first_class, -1) << "free, at rest";
    const Vec3 F = 20.0 * across_link4();
    rig.first_collision = rig.first_class = -1;
    const long t0 = rig.cycle_count;
    rig.set_push(push_at(rig.plant, model::Frame::kLink4, kOnLink4, F), slow ? 0.3 : 0.001);
    rig.run(600);
    std::printf("%s push: first class after %ld cycles, first collision after %ld\n",
                slow ? "slow" : "fast", rig.first_class - t0, rig.first_collision - t0);
    if (slow) {
      EXPECT_EQ(rig.first_collision, -1);
      ASSERT_GE(rig.first_class, 0);
      EXPECT_EQ(rig.out.collision.contact_class, ContactClass::kContact);
      EXPECT_EQ(rig.out.collision.link, 4);
      EXPECT_TRUE(rig.out.status.has(Flag::kContact));
      EXPECT_FALSE(rig.out.status.has(Flag::kCollision));
    } else {
      ASSERT_GE(rig.first_collision, 0);
      EXPECT_LE(rig.first_collision - t0, 5);
    }
  }
  // Identification at the impact (the point is on link 4's segment).
  ImpactRig<CaseIII> rig;
  rig.cfg.collision.enabled = true;
  rig.cfg.collision.reaction = CollisionReaction::kContinue;
  rig.cfg.fallback.enabled = false;
  rig.start();
  rig.run(100);
  const Vec3 F = 20.0 * across_link4();
  rig.set_push(push_at(rig.plant, model::Frame::kLink4, kOnLink4, F), 0.001);
  rig.first_collision = -1;
  rig.run(30);
  EXPECT_GE(rig.first_collision, 0);
  // 30 ms later the impact part has passed (r_hp decays with 1/w_c = 7 ms): a contact
  // while the force is held, the event's link and torque still reported.
  EXPECT_EQ(rig.out.collision.contact_class, ContactClass::kContact);
  EXPECT_EQ(rig.out.collision.link, 4);
  EXPECT_TRUE(rig.out.status.has(Flag::kContact));
  std::printf("impact: identified force %.3g %.3g %.3g N, fit residual %.3g\n",
              rig.out.collision.force.x(), rig.out.collision.force.y(),
              rig.out.collision.force.z(), rig.out.collision.fit_residual);
  // After 30 ms the fast residual has converged and its low pass latched at the onset
  // (2 ms in) is still small: the collision torque e is the push's (r -> -tau_ext),
  // and the identified force reproduces it. (At this pose the force is in the arm's plane: joints 2 and 4 only
  // see it, and the force's two components and the point are not all identifiable;
  // CollisionIdentification covers the well-posed case.)
  const Vec7 r_true = -rig.plant.tau_ext;
  EXPECT_LT((rig.out.collision.torque - r_true).norm(), 0.05 * r_true.norm());
  EXPECT_LT(rig.out.collision.fit_residual, 0.01 * r_true.norm());
  EXPECT_EQ(rig.out.mode, Mode::kTasks);  // continue: the tasks go on
  // Disabled: nothing reported, no flag.
  ImpactRig<CaseIII> off;
  off.cfg.fallback.enabled = false;
  off.start();
  off.set_push(push_at(off.plant, model::Frame::kLink4, kOnLink4, 3.0 * F), 0.001);
  off.run(100);
  EXPECT_EQ(off.first_class, -1);
  EXPECT_FALSE(off.out.status.has(Flag::kCollision) || off.out.status.has(Flag::kContact));
  EXPECT_EQ(off.out.collision.residual, Vec7::Zero());
}

// Continue: the torque is exactly the controller's without collision handling.
TEST(CollisionReaction, ContinueTorqueIsTheTasksTorque) {
  ImpactRig<CaseIII> on;
  on.cfg.collision.enabled = true;
  on.cfg.collision.reaction = CollisionReaction::kContinue;
  on.start();
  Controller<CaseIII> off(model::nominal_params());
  auto cfg_off = on.cfg;
  cfg_off.collision.enabled = false;
  ASSERT_EQ(off.configure(cfg_off), Status::kOk);
  ASSERT_EQ(off.start(on.plant.q, on.plant.qd, on.plant.tip_force()), Status::kOk);
  on.set_push(on.plant.push_torque(model::Frame::kLink5, Vec3(0, 60, 20)), 0.001);
  bool collided = false;
  for (int k = 0; k < 300; ++k) {
    const Input in = on.input();
    const Output<CaseIII>& o = off.step(in);
    on.run(1);
    ASSERT_EQ(on.last_in.q, in.q);
    EXPECT_EQ(on.out.tau, o.tau) << k;
    collided = collided || on.out.collision.contact_class == ContactClass::kCollision;
  }
  EXPECT_TRUE(collided);
}

// Reflex: tau = g + K_R e - s D qd with the previous cycle's collision torque e (reported
// in Output::collision.torque) and the damping factor s (Output::joint_gain_scale), for
// reflex_time; then the joint impedance at the pose reached, held until clear_collision().
TEST(CollisionReaction, ReflexTorqueThenHoldUntilCleared) {
  ImpactRig<CaseIII> rig;
  auto& cc = rig.cfg.collision;
  cc.enabled = true;
  cc.reaction = CollisionReaction::kReflex;
  cc.reflex_gain = (Vec7() << 1.0, 0.8, 1.2, 1.0, 0.5, 0.7, 0.9).finished();
  cc.reflex_time = 0.1;
  rig.cfg.fallback.enabled = false;
  rig.start();
  rig.run(100);  // past startup_blanking
  rig.set_push(push_at(rig.plant, model::Frame::kLink4, kOnLink4, 40.0 * across_link4()), 0.001);
  while (rig.first_collision < 0 && rig.cycle_count < 200) rig.run(1);
  ASSERT_GE(rig.first_collision, 0);
  EXPECT_EQ(rig.out.collision.link, 4);
  EXPECT_TRUE(rig.out.collision.reacting);
  model::Workspace ws{};
  const model::Params p = model::nominal_params();
  const Vec7 q_struck = rig.last_in.q;
  const Vec7 r_push = -rig.push;  // r -> -tau_ext
  int reflex_cycles = 0, hold_cycles = 0;
  Vec7 anchor = Vec7::Zero();
  for (int k = 0; k < 400; ++k) {
    if (k == 150) rig.set_push(Vec7::Zero(), 1e-9);  // the push ends during the hold
    rig.run(1);
    ASSERT_EQ(rig.out.mode, Mode::kCollisionReaction) << k;
    model::update_dynamics(p, ws, rig.last_in.q, rig.last_in.qd);
    const Vec7 s = rig.out.joint_gain_scale;
    const Vec7& q = rig.last_in.q;
    const Vec7& qd = rig.last_in.qd;
    const Vec7 reflex = ws.g + cc.reflex_gain.cwiseProduct(rig.prev.collision.torque) -
                        s.cwiseProduct(cc.hold_damping).cwiseProduct(qd);
    if (hold_cycles == 0 && (rig.out.tau_command - reflex).norm() < 1e-9) {
      ++reflex_cycles;
      continue;
    }
    if (hold_cycles == 0) anchor = q;  // the first holding cycle anchors the hold
    const Vec7 hold =
        ws.g + s.cwiseProduct(cc.hold_stiffness.cwiseProduct(anchor - q) -
                              cc.hold_damping.cwiseProduct(qd));
    EXPECT_LT((rig.out.tau_command - hold).norm(), 1e-9) << k;
    ++hold_cycles;
  }
  Eigen::Index jm = 0;
  r_push.cwiseAbs().maxCoeff(&jm);
  std::printf("reflex: %d cycles, then %d holding; moved %.3g rad (joint %d: %.3g, push "
              "torque on it %.3g N m)\n",
              reflex_cycles, hold_cycles, (anchor - q_struck).norm(), static_cast<int>(jm + 1),
              anchor(jm) - q_struck(jm), r_push(jm));
  // reflex_time = 0.1 s at 1 ms (one more cycle if the accumulated time rounds below).
  EXPECT_GE(reflex_cycles, 100);
  EXPECT_LE(reflex_cycles, 101);
  // The arm gave way: it moved in the direction of the push's largest joint torque.
  EXPECT_GT((anchor(jm) - q_struck(jm)) * r_push(jm), 0.0);
  rig.run(2000);
  std::printf("hold: |qd| %s\n", ::testing::PrintToString(rig.plant.qd.transpose()).c_str());
  EXPECT_EQ(rig.out.mode, Mode::kCollisionReaction);
  EXPECT_LT(rig.plant.qd.cwiseAbs().maxCoeff(), 1e-2);  // holding still
  rig.ctrl.clear_collision();
  rig.run(1);
  EXPECT_EQ(rig.out.mode, Mode::kTasks);
  EXPECT_FALSE(rig.out.collision.reacting);
}

// Stop: tau = g + C qd + M a, a = clamp(-qd / (10 dt), +-a_max), while moving; the
// joint deceleration stays within the bound; then the hold.
TEST(CollisionReaction, StopTorqueAndBoundedDeceleration) {
  ImpactRig<CaseIII> rig;
  auto& cc = rig.cfg.collision;
  cc.enabled = true;
  cc.reaction = CollisionReaction::kStop;
  cc.stop_deceleration = 2.0;
  rig.cfg.fallback.enabled = false;
  rig.start();
  rig.run(100);  // past startup_blanking
  rig.plant.qd = (Vec7() << 0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4).finished();  // moving
  rig.set_push(push_at(rig.plant, model::Frame::kLink4, kOnLink4, 60.0 * across_link4()), 0.001);
  while (rig.first_collision < 0 && rig.cycle_count < 130) rig.run(1);
  ASSERT_GE(rig.first_collision, 0);
  rig.set_push(Vec7::Zero(), 1e-9);
  model::Workspace ws{};
  const model::Params p = model::nominal_params();
  Vec7 qd_prev = rig.plant.qd;
  double worst = 0.0;
  int stopping = 0;
  for (int k = 0; k < 1500; ++k) {
    rig.run(1);
    ASSERT_EQ(rig.out.mode, Mode::kCollisionReaction);
    const Vec7& qd = rig.last_in.qd;
    if (qd.cwiseAbs().maxCoeff() >= 0.01 && stopping == k) {  // still braking
      model::update_dynamics(p, ws, rig.last_in.q, qd);
      const Vec7 a = (-qd / (10.0 * 1e-3)).cwiseMax(-2.0).cwiseMin(2.0);
      const Vec7 expected = ws.g + ws.C * qd + ws.M * a;
      EXPECT_LT((rig.out.tau_command - expected).norm(), 1e-9) << k;
      ++stopping;
    }
    worst = std::max(worst, ((rig.plant.qd - qd_prev) / 1e-3).cwiseAbs().maxCoeff());
    qd_prev = rig.plant.qd;
  }
  std::printf("stop: %d braking cycles, largest joint deceleration %.3g rad/s^2 (bound 2), "
              "final |qd| %.3g\n",
              stopping, worst, rig.plant.qd.cwiseAbs().maxCoeff());
  EXPECT_GT(stopping, 50);  // 0.4 rad/s at 2 rad/s^2: about 200 ms
  EXPECT_LT(worst, 2.0 * 1.05);  // the model plant is the controller's model
  EXPECT_LT(rig.plant.qd.cwiseAbs().maxCoeff(), 1e-2);
}

TEST(CollisionConfigRanges, AreChecked) {
  Controller<CaseIII> c(model::nominal_params());
  auto cfg = default_config<CaseIII>();
  cfg.collision.enabled = true;
  EXPECT_EQ(c.configure(cfg), Status::kOk);
  auto bad = cfg;
  bad.collision.upper(2) = bad.collision.lower(2);  // upper must be above lower
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.impact(0) = 0.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.detection_gain = 5000.0;  // K dt = 5 > 2 (trapezoid)
  EXPECT_EQ(c.configure(bad), Status::kObserverUnstable);
  bad = cfg;
  bad.collision.impact_corner = 600.0;  // above K_det: no band pass
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.hold_damping(6) = 0.01;  // < 4 dt K
  EXPECT_EQ(c.configure(bad), Status::kGainOutOfRange);
  bad = cfg;
  bad.collision.release_fraction = 1.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.segment_end[3] = Vec3(0, 0, std::nan(""));
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
}

}  // namespace
}  // namespace lwrctl::firmware
