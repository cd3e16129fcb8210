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
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kContact)
        << j;
    r(j) = -c.lower(j) * 0.99;  // just below (either sign): nothing
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone)
        << j;
    r(j) = -c.upper(j) * 1.01;  // above the upper level: a collision
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class,
              ContactClass::kCollision)
        << j;
    r(j) = c.upper(j) * 0.99;
    EXPECT_EQ(classify(c, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kContact)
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
  EXPECT_EQ(classify(c, zero, hp, qd, ContactClass::kNone).contact_class, ContactClass::kCollision);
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

// Issue 19: the margin the levels use is the smallest of the last margin_hold_cycles + 1
// cycles' (held_margin): a margin that rises (an impact's own speed and the controller's
// answer to it) takes effect margin_hold_cycles later, one that falls at once; with 0
// it is this cycle's. An impact whose r_hp is above the level of the motion before it
// but below the level its own blow raised is a collision with the hold and nothing
// without it.
TEST(CollisionClassify, HeldMarginIsTheSmallestOfTheLastCycles) {
  CollisionConfig c{};
  EXPECT_EQ(c.margin_hold_cycles, 0);  // off by default (collision.hpp)
  c.margin_hold_cycles = 4;
  const Vec7 low = Vec7::Constant(0.2), high = Vec7::Constant(2.0);
  MarginHold h{};
  for (int k = 0; k < 10; ++k) EXPECT_EQ(held_margin(c, h, low), low) << k;
  for (int k = 0; k < c.margin_hold_cycles; ++k)
    EXPECT_EQ(held_margin(c, h, high), low) << "rise held, cycle " << k;
  EXPECT_EQ(held_margin(c, h, high), high) << "after margin_hold_cycles";
  EXPECT_EQ(held_margin(c, h, low), low) << "a fall at once";
  Vec7 mixed = high;
  mixed(2) = 0.1;  // per joint
  const Vec7 m = held_margin(c, h, mixed);
  EXPECT_EQ(m(2), 0.1);
  EXPECT_EQ(m(0), low(0));
  // Without the hold: this cycle's margin.
  CollisionConfig none = c;
  none.margin_hold_cycles = 0;
  MarginHold h0{};
  EXPECT_EQ(held_margin(none, h0, low), low);
  EXPECT_EQ(held_margin(none, h0, high), high);
  // The impact: qd on joint 1 kicked from 0 to 2 rad/s by the blow, r_hp at the level of
  // rest plus half the kick's speed margin.
  const Vec7 zero = Vec7::Zero();
  Vec7 qd_kick = Vec7::Zero();
  qd_kick(0) = 2.0;
  Vec7 hp = Vec7::Zero();
  hp(0) = c.impact(0) + 0.5 * c.speed_margin(0) * 2.0;
  for (const int hold : {4, 0}) {
    CollisionConfig cc = c;
    cc.margin_hold_cycles = hold;
    MarginHold mh{};
    for (int k = 0; k < 20; ++k) (void)held_margin(cc, mh, level_margin(cc, zero, zero));
    const Classification k = classify_on_margin(
        cc, zero, hp, held_margin(cc, mh, level_margin(cc, qd_kick, zero)), ContactClass::kNone);
    EXPECT_EQ(k.contact_class, hold > 0 ? ContactClass::kCollision : ContactClass::kNone) << hold;
  }
  // classify() is classify_on_margin() on this cycle's level_margin().
  const Classification a = classify(c, zero, hp, qd_kick, ContactClass::kNone);
  const Classification b =
      classify_on_margin(c, zero, hp, level_margin(c, qd_kick, zero), ContactClass::kNone);
  EXPECT_EQ(a.impact_level, b.impact_level);
  EXPECT_EQ(a.contact_class, b.contact_class);
}

// A point on the collision surface of link `link` (CollisionConfig::shapes, its DH frame)
// at axial position t in [-1, 1] of the half length and angle `angle` around the axis (for
// the tool sphere: t = cos of the polar angle); `normal` is the outward normal.
Vec3 surface_point(const CollisionConfig& c, int link, double t, double angle,
                   Vec3* normal = nullptr) {
  const ContactShape& sh = c.shapes[static_cast<std::size_t>(link - 1)];
  const Vec3 a = sh.axis, u = a.unitOrthogonal(), v = a.cross(u);
  Vec3 n;
  Vec3 p;
  if (sh.half_length > 0) {
    n = std::cos(angle) * u + std::sin(angle) * v;
    p = sh.center + t * sh.half_length * a + sh.radius * n;
  } else {
    const double st = std::sqrt(std::max(0.0, 1.0 - t * t));
    n = t * a + st * (std::cos(angle) * u + std::sin(angle) * v);
    p = sh.center + sh.radius * n;
  }
  if (normal) *normal = n;
  return p;
}

// Issue 19 item 2: the levels from the stated uncertainty (derive_detection_levels()).
// A noisy standstill through the firmware's observer and r_hp recurrence, classified on the
// derived noise levels alone (base levels and margin zero): at a stated false-alarm
// target high enough to be measured (1e-3 per signal and cycle), every signal exceeds its
// level at the stated per-sample rate (the Gaussian tail; the count within 20 % of it), and
// the collision-class cycles stay within the union bound R dt / 3600 per cycle. Had
// detection_noise() underestimated the noise by 10 %, each signal would exceed 3.1x as often.
TEST(CollisionLevels, NoisyStandstillStaysWithinTheDerivedBoundAtTheStatedRate) {
  const double dt = 1e-3, sigma = 1e-2;
  CollisionConfig cc{};
  const double p = 1e-3;  // per signal and cycle
  cc.false_alarms_per_hour = p * 3600.0 * 14.0 / dt;
  SensorModel sm{};
  sm.qd_noise = sigma;
  Mat7 M = Mat7::Identity() * 0.02;
  M.topLeftCorner<4, 4>() << 2.5, 0.4, 0.3, 0.1, 0.4, 2.0, 0.2, 0.3, 0.3, 0.2, 0.6, 0.1, 0.1, 0.3,
      0.1, 0.5;
  Vec7 row;
  for (int j = 0; j < 7; ++j) row(j) = M.row(j).norm();
  const DetectionLevels lv = derive_detection_levels(cc, sm, ModelUncertainty{}, false, row, dt);
  EXPECT_NEAR(std::erfc(lv.sigmas / std::numbers::sqrt2), p, 1e-9 * p);
  CollisionConfig noisy = cc;
  noisy.lower.setZero();
  noisy.upper.setZero();
  noisy.impact.setZero();
  noisy.residual_noise = lv.noise.residual;
  noisy.impact_noise = lv.noise.impact;
  noisy.noise_sigmas = lv.sigmas;
  ObserverConfig oc{};
  oc.gain.setConstant(cc.detection_gain);
  MomentumObserver o{};
  observer_start(o, M, Vec7::Zero());
  std::mt19937_64 rng(1919);
  std::normal_distribution<double> g(0.0, sigma);
  const double alpha = cc.impact_corner * dt / (1.0 + cc.impact_corner * dt);
  Vec7 low = Vec7::Zero();
  std::array<long, 7> over_r{}, over_hp{};
  long alarm_cycles = 0;
  const long kSamples = 400000;
  for (long k = 0; k < kSamples + 100; ++k) {
    Vec7 qd;
    for (int j = 0; j < 7; ++j) qd(j) = g(rng);
    observer_update(oc, o, M * qd, Vec7::Zero(), Vec7::Zero(), dt);
    low += alpha * (o.r - low);
    if (k < 100) continue;  // the start's transient
    const Vec7 hp = o.r - low;
    const Classification c = classify_on_margin(noisy, o.r, hp, Vec7::Zero(), ContactClass::kNone);
    if (c.contact_class == ContactClass::kCollision) ++alarm_cycles;
    for (int j = 0; j < 7; ++j) {
      if (std::abs(o.r(j)) > c.upper_level(j)) ++over_r[static_cast<std::size_t>(j)];
      if (std::abs(hp(j)) > c.impact_level(j)) ++over_hp[static_cast<std::size_t>(j)];
    }
  }
  const double expected = p * static_cast<double>(kSamples);
  for (std::size_t j = 0; j < 7; ++j) {
    EXPECT_NEAR(static_cast<double>(over_r[j]) / expected, 1.0, 0.2) << "r_det, joint " << j + 1;
    EXPECT_NEAR(static_cast<double>(over_hp[j]) / expected, 1.0, 0.2) << "r_hp, joint " << j + 1;
  }
  EXPECT_LE(static_cast<double>(alarm_cycles),
            cc.false_alarms_per_hour * dt / 3600.0 * static_cast<double>(kSamples));
  EXPECT_GT(alarm_cycles, 0);  // not a vacuous bound
}

// The velocity-window tests' configuration: N 5, baseline 20, one cycle of sensor delay.
CollisionConfig window_config() {
  CollisionConfig cc{};
  cc.velocity_window = 5;
  cc.velocity_window_baseline = 20;
  cc.velocity_window_delay = 1;
  return cc;
}

// Issue 19, the velocity-window test (collision.hpp, velocity_window_update()): a noisy
// standstill, white qd noise through the paper's observer (K = 50, the trapezoid; its r is
// the model acceleration M^-1 r the window subtracts) and the window (N 5, baseline 20,
// delay 1). Each joint's |W| exceeds z sigma_W (velocity_window_noise()) at the per-sample
// rate of z (within 20 %), whatever M. Had the noise been taken as the two samples' sqrt 2
// sigma_qd (the baseline and r left out, about 13 % low), each joint would exceed it
// several times as often.
TEST(VelocityWindow, NoisyStandstillExceedsItsNoiseLevelAtTheStatedRate) {
  const double dt = 1e-3, sigma = 1e-2;
  const CollisionConfig cc = window_config();
  ObserverConfig oc{};  // the paper's K = 50, trapezoid
  const Vec7 noise =
      velocity_window_noise(oc.gain, false, cc.velocity_window, cc.velocity_window_baseline,
                            cc.velocity_window_delay, sigma, dt);
  const double p = 1e-3;  // per joint and cycle
  const double z = sigma_multiple(p * 3600.0 / dt, dt, 1);
  EXPECT_NEAR(std::erfc(z / std::numbers::sqrt2), p, 1e-9 * p);
  for (int j = 0; j < 7; ++j) {
    EXPECT_GT(noise(j), 1.1 * std::numbers::sqrt2 * sigma) << "joint " << j + 1;  // not sqrt 2
    EXPECT_LT(noise(j), 2.0 * sigma) << "joint " << j + 1;
  }
  Mat7 M = Mat7::Identity() * 0.02;
  M.topLeftCorner<4, 4>() << 2.5, 0.4, 0.3, 0.1, 0.4, 2.0, 0.2, 0.3, 0.3, 0.2, 0.6, 0.1, 0.1, 0.3,
      0.1, 0.5;
  Cholesky<7> M_factor;
  M_factor.compute(M);
  MomentumObserver o{};
  observer_start(o, M, Vec7::Zero());
  VelocityWindow w{};
  std::mt19937_64 rng(2019);
  std::normal_distribution<double> g(0.0, sigma);
  std::array<long, 7> over{}, over_naive{};
  Vec7 accel_prev = Vec7::Zero();
  const long kSamples = 400000;
  for (long k = 0; k < kSamples + 200; ++k) {
    Vec7 qd;
    for (int j = 0; j < 7; ++j) qd(j) = g(rng);
    observer_update(oc, o, M * qd, Vec7::Zero(), Vec7::Zero(), dt);
    Vec7 W;
    const bool ready = velocity_window_update(cc.velocity_window, cc.velocity_window_baseline,
                                              cc.velocity_window_delay, w, qd, accel_prev * dt, W);
    accel_prev = M_factor.solve(o.r);  // a = M^-1 (tau + r + b) at a standstill: M^-1 r
    if (k < 200 || !ready) continue;   // the observer's start
    for (int j = 0; j < 7; ++j) {
      if (std::abs(W(j)) > z * noise(j)) ++over[static_cast<std::size_t>(j)];
      if (std::abs(W(j)) > z * std::numbers::sqrt2 * sigma)
        ++over_naive[static_cast<std::size_t>(j)];
    }
  }
  const double expected = p * static_cast<double>(kSamples);
  for (std::size_t j = 0; j < 7; ++j) {
    EXPECT_NEAR(static_cast<double>(over[j]) / expected, 1.0, 0.2) << "joint " << j + 1;
    EXPECT_GT(static_cast<double>(over_naive[j]) / expected, 2.0) << "joint " << j + 1;
  }
}

// An impulse of torque J [N m s] on joint 3 of an arm at rest, exact sensors with a delay
// of one cycle: the checked velocities step by dv = M^-1 e_3 J in the cycle the delayed
// measurement shows it, and W is exactly dv there (the observer's answer to the step
// enters the model acceleration one cycle later, and the window's alignment D cycles after
// that). So the test fires in that cycle exactly when J exceeds the closed form's
// J* = min_j level_j / |(M^-1)_j3| (level at rest: N dt |M^-1| t_W): at 1.02 J* it fires in
// that cycle and not before, at 0.98 J* in no cycle (W only falls as r follows).
TEST(VelocityWindow, ImpulseOnOneJointFiresInTheCycleTheClosedFormSays) {
  const double dt = 1e-3;
  const CollisionConfig cc = window_config();
  ObserverConfig oc{};
  Mat7 M = Mat7::Identity() * 0.02;
  M.topLeftCorner<4, 4>() << 2.5, 0.4, 0.3, 0.1, 0.4, 2.0, 0.2, 0.3, 0.3, 0.2, 0.6, 0.1, 0.1, 0.3,
      0.1, 0.5;
  Cholesky<7> M_factor;
  M_factor.compute(M);
  const Mat7 Minv = M_factor.inverse();
  const Vec7 level =
      velocity_window_level(cc, 0.0, Vec7::Zero(), Minv.cwiseAbs(), Vec7::Zero(), Vec7::Zero(), dt);
  const Vec7 per_unit = Minv.col(2);  // dv per N m s on joint 3
  double J_star = 1e300;
  for (int j = 0; j < 7; ++j) J_star = std::min(J_star, level(j) / std::abs(per_unit(j)));
  const int kStep = 60;  // the plant's velocity steps in cycle 60, measured in cycle 61
  for (const double scale : {1.02, 0.98}) {
    MomentumObserver o{};
    observer_start(o, M, Vec7::Zero());
    VelocityWindow w{};
    Vec7 accel_prev = Vec7::Zero();
    int first = -1;
    for (int k = 0; k < 200; ++k) {
      const Vec7 qd = k >= kStep + cc.velocity_window_delay ? Vec7(scale * J_star * per_unit)
                                                            : Vec7(Vec7::Zero());
      observer_update(oc, o, M * qd, Vec7::Zero(), Vec7::Zero(), dt);
      Vec7 W;
      const bool ready =
          velocity_window_update(cc.velocity_window, cc.velocity_window_baseline,
                                 cc.velocity_window_delay, w, qd, accel_prev * dt, W);
      accel_prev = M_factor.solve(o.r);
      if (k == kStep + cc.velocity_window_delay) {
        ASSERT_TRUE(ready);
        EXPECT_LT((W - qd).cwiseAbs().maxCoeff(), 1e-12) << "W is dv in the first cycle";
      }
      if (ready && first < 0 && (W.cwiseAbs().array() > level.array()).any()) first = k;
    }
    if (scale > 1.0) {
      EXPECT_EQ(first, kStep + cc.velocity_window_delay);
    } else {
      EXPECT_EQ(first, -1);
    }
  }
}

// Issue 19: the levels' noise through the velocity estimator (detection_noise() with an
// EstimatorNoise). A noisy standstill, q and qd white (no quantization: a constant position
// would quantize to a constant), through the firmware's own filter (estimator_update with
// the gains estimator_noise() holds) into M qd^, the observer with K_det and the r_hp
// recurrence: the standard deviations of r_det and r_hp agree with the derived ones per
// joint within the sampling error (3 %). Both channels matter: with the q noise left out of
// the derivation, or the measured qd's noise (no filter) put in, a joint fails by more.
TEST(CollisionLevels, EstimatorNoiseIsTheFilteredObserversNoise) {
  const double dt = 1e-3;
  CollisionConfig cc{};
  SensorModel sm{};
  sm.q_noise = 1e-4;
  sm.qd_noise = 1e-2;
  sm.encoder_counts_per_rev = 0.0;
  sm.estimator = true;
  Mat7 M = Mat7::Identity() * 0.02;
  M.topLeftCorner<4, 4>() << 2.5, 0.4, 0.3, 0.1, 0.4, 2.0, 0.2, 0.3, 0.3, 0.2, 0.6, 0.1, 0.1, 0.3,
      0.1, 0.5;
  Cholesky<7> F;
  F.compute(M);
  Vec7 row;
  for (int j = 0; j < 7; ++j) row(j) = M.row(j).norm();
  const EstimatorNoise est = estimator_noise(sm, M, F, dt);
  ASSERT_FALSE(est.gains.passthrough);
  EXPECT_NEAR(est.q_sigma, 1e-4, 1e-15);
  for (int j = 0; j < 7; ++j) EXPECT_NEAR(est.row_weights.row(j).sum(), 1.0, 1e-12);
  const DetectionNoise n = detection_noise(cc, false, sm.qd_noise, row, dt, &est);
  const DetectionNoise raw = detection_noise(cc, false, sm.qd_noise, row, dt);
  EstimatorNoise no_q = est;
  no_q.q_sigma = 0.0;
  const DetectionNoise without_q = detection_noise(cc, false, sm.qd_noise, row, dt, &no_q);
  // derive_detection_levels() takes the filter only when the sensor model has it on.
  EXPECT_EQ(derive_detection_levels(cc, sm, ModelUncertainty{}, false, row, dt, &est).noise.impact,
            n.impact);
  SensorModel off = sm;
  off.estimator = false;
  EXPECT_EQ(derive_detection_levels(cc, off, ModelUncertainty{}, false, row, dt, &est).noise.impact,
            raw.impact);

  SensingState s{};
  sensing_reset(s);
  ObserverConfig oc{};
  oc.gain.setConstant(cc.detection_gain);
  MomentumObserver o{};
  observer_start(o, M, Vec7::Zero());
  std::mt19937_64 rng(1920);
  std::normal_distribution<double> gq(0.0, sm.q_noise), gv(0.0, sm.qd_noise);
  const double alpha = cc.impact_corner * dt / (1.0 + cc.impact_corner * dt);
  Vec7 low = Vec7::Zero(), sr = Vec7::Zero(), shp = Vec7::Zero();
  const long kSamples = 400000, kSettle = 20000;  // the filter's transient from its first sample
  for (long k = 0; k < kSamples + kSettle; ++k) {
    Vec7 q, qd;
    for (int j = 0; j < 7; ++j) {
      q(j) = gq(rng);
      qd(j) = gv(rng);
    }
    s.q_used = q;
    s.qd_used = qd;
    estimator_update(est.gains, s, q, qd, SensingResult{}, dt);
    observer_update(oc, o, M * s.qd_estimate, Vec7::Zero(), Vec7::Zero(), dt);
    low += alpha * (o.r - low);
    if (k < kSettle) continue;
    sr += o.r.cwiseAbs2();
    shp += (o.r - low).cwiseAbs2();
  }
  double worst_without_q = 0.0;
  for (int j = 0; j < 7; ++j) {
    const double er = std::sqrt(sr(j) / kSamples), ehp = std::sqrt(shp(j) / kSamples);
    EXPECT_NEAR(er / n.residual(j), 1.0, 0.03) << "r_det, joint " << j + 1;
    EXPECT_NEAR(ehp / n.impact(j), 1.0, 0.03) << "r_hp, joint " << j + 1;
    EXPECT_LT(n.impact(j), 0.8 * raw.impact(j)) << "the filter lowers the noise, joint " << j + 1;
    worst_without_q = std::max(worst_without_q, std::abs(ehp / without_q.impact(j) - 1.0));
    std::printf("joint %d: r_hp sigma %.4g N m (derived %.4g, measured qd %.4g, without q %.4g)\n",
                j + 1, ehp, n.impact(j), raw.impact(j), without_q.impact(j));
  }
  EXPECT_GT(worst_without_q, 0.03) << "the q channel's share is within the tolerance";
}

// The derivation moves as its formula says: twice the qd noise, twice the noise terms (z
// unchanged); a target ten times lower, the z of a tail ten times thinner; a Coulomb bound
// raised on one joint, that joint's impact model by 2 P_step x the change and no other; the
// band pass's constants are the continuous ones' within the discretization (P_step =
// K/(K - w_c) (e^(-w_c t*) - e^(-K t*)) at t* = ln(K/w_c)/(K - w_c), H_ramp = 1/w_c); the
// intended ramp's share pi upper / (2 T_r) x H_ramp.
TEST(CollisionLevels, DerivedLevelsMoveAsTheFormulaSays) {
  const double dt = 1e-3;
  CollisionConfig cc{};
  SensorModel sm{};
  sm.qd_noise = 1e-2;
  const Vec7 row = (Vec7() << 2.8, 2.9, 0.9, 1.1, 0.02, 0.02, 0.001).finished();
  const ModelUncertainty mu{};
  const DetectionLevels a = derive_detection_levels(cc, sm, mu, false, row, dt);
  EXPECT_NEAR(a.sigmas, 6.0, 0.01);  // 0.1 per hour, 1 ms, 14 signals (the default)
  EXPECT_NEAR(cc.noise_sigmas, a.sigmas, 0.01);
  sm.qd_noise = 2e-2;
  const DetectionLevels b = derive_detection_levels(cc, sm, mu, false, row, dt);
  EXPECT_LT((b.noise.residual - 2.0 * a.noise.residual).norm(), 1e-12);
  EXPECT_LT((b.noise.impact - 2.0 * a.noise.impact).norm(), 1e-12);
  EXPECT_LT((b.impact_level() - a.impact_level() - a.sigmas * a.noise.impact).norm(), 1e-9);
  EXPECT_EQ(b.sigmas, a.sigmas);
  CollisionConfig rare = cc;
  rare.false_alarms_per_hour = cc.false_alarms_per_hour / 10.0;
  const DetectionLevels c = derive_detection_levels(rare, sm, mu, false, row, dt);
  EXPECT_NEAR(std::erfc(c.sigmas / std::numbers::sqrt2) / std::erfc(a.sigmas / std::numbers::sqrt2),
              0.1, 1e-6);
  EXPECT_GT(c.sigmas, a.sigmas);
  ModelUncertainty mu2 = mu;
  mu2.coulomb(2) += 0.1;
  const DetectionLevels d = derive_detection_levels(cc, sm, mu2, false, row, dt);
  Vec7 delta = Vec7::Zero();
  delta(2) = 2.0 * a.step_peak * 0.1;
  EXPECT_LT((d.impact_model - a.impact_model - delta).norm(), 1e-12);
  // The discrete band pass tends to the continuous one as K_det dt -> 0 (at 1 ms, K_det dt =
  // 0.5: P_step 0.571 against 0.597).
  const double K = cc.detection_gain, w = cc.impact_corner, ts = std::log(K / w) / (K - w);
  const DetectionLevels fine = derive_detection_levels(cc, sm, mu, false, row, 1e-5);
  EXPECT_NEAR(fine.step_peak / (K / (K - w) * (std::exp(-w * ts) - std::exp(-K * ts))), 1.0, 2e-3);
  EXPECT_NEAR(fine.ramp_gain * w, 1.0, 2e-3);
  EXPECT_LT(a.step_peak, 0.6);
  EXPECT_GT(a.step_peak, 0.5);
  for (int j = 0; j < 7; ++j)
    EXPECT_NEAR(a.impact_model(j),
                2.0 * a.step_peak * mu.coulomb(j) +
                    a.ramp_gain * std::numbers::pi / (2.0 * mu.intended_ramp_time) * cc.upper(j),
                1e-12);
  EXPECT_EQ(a.inertia_error, mu.mass_fraction);
  // The noise at the pose (noise_row_bound): derived on a bound twice the rows of M and
  // scaled by noise_pose_scale() it is the noise derived on the rows themselves; a row above
  // the bound is not scaled up (min 1), and a zero bound leaves its joint unscaled.
  {
    Mat7 M = Mat7::Identity() * 0.02;
    M.topLeftCorner<2, 2>() << 1.3, 0.2, 0.2, 1.6;
    Vec7 r;
    for (int j = 0; j < 7; ++j) r(j) = M.row(j).norm();
    sm.qd_noise = 1e-2;
    CollisionConfig pc = cc;
    pc.noise_row_bound = 2.0 * r;
    pc.noise_row_bound(6) = 0.0;
    pc.noise_row_bound(5) = 0.5 * r(5);
    const DetectionNoise at_bound = derive_detection_levels(pc, sm, mu, false, 2.0 * r, dt).noise;
    const DetectionNoise at_pose = derive_detection_levels(pc, sm, mu, false, r, dt).noise;
    const Vec7 s = noise_pose_scale(pc, M);
    for (int j = 0; j < 5; ++j) {
      EXPECT_NEAR(s(j) * at_bound.residual(j), at_pose.residual(j), 1e-12 * at_pose.residual(j));
      EXPECT_NEAR(s(j) * at_bound.impact(j), at_pose.impact(j), 1e-12 * at_pose.impact(j));
    }
    EXPECT_EQ(s(5), 1.0);
    EXPECT_EQ(s(6), 1.0);
    const Vec7 zero = Vec7::Zero();
    const Classification k =
        classify_on_margin(pc, zero, zero, zero, ContactClass::kNone,
                           s.cwiseProduct(at_bound.residual), s.cwiseProduct(at_bound.impact));
    EXPECT_NEAR(k.impact_level(0), pc.impact(0) + pc.noise_sigmas * at_pose.impact(0), 1e-9);
  }
  // Exact sensors: no noise term.
  sm.qd_noise = 0.0;
  EXPECT_EQ(derive_detection_levels(cc, sm, mu, false, row, dt).noise.impact, Vec7::Zero());
}

// tau_ext = -J_c^T F of a 20 N force on link L reaches joints 1..L only (r -> J_c^T F).
// On every link, at several poses and surface points: a force with the largest torque on
// joint L (along J's column of joint L) is isolated at L; a force in a random direction
// is never isolated distally, and at L whenever its torque on joint L is clearly above
// the isolation threshold (twice; below, the rule's stated ambiguity: proximal).
// Issue 19: the levels' noise margin. detection_noise() against the firmware's own
// observer (observer_update, both discretizations) and the r_hp recurrence of
// update_collision fed with M n, n white qd noise: the standard deviations agree within
// the sampling error (2e5 correlated samples: 2 %), and the trapezoid's r_det is the
// closed form g sqrt(2 / (1 + a)) sigma_qd |M_j,:|. classify() adds noise_sigmas of them.
TEST(CollisionClassify, NoiseMarginIsTheObserversNoise) {
  CollisionConfig cc{};
  const double dt = 1e-3, sigma = 1e-2;
  Mat7 M = Mat7::Identity() * 0.02;
  M.topLeftCorner<4, 4>() << 2.5, 0.4, 0.3, 0.1, 0.4, 2.0, 0.2, 0.3, 0.3, 0.2, 0.6, 0.1, 0.1, 0.3,
      0.1, 0.5;
  M(6, 6) = 0.004;
  Vec7 row;
  for (int j = 0; j < 7; ++j) row(j) = M.row(j).norm();
  for (const bool euler : {false, true}) {
    const DetectionNoise n = detection_noise(cc, euler, sigma, row, dt);
    ObserverConfig oc{};
    oc.gain.setConstant(cc.detection_gain);
    oc.discretization = euler ? ObserverDiscretization::kEuler : ObserverDiscretization::kTrapezoid;
    MomentumObserver o{};
    observer_start(o, M, Vec7::Zero());
    std::mt19937_64 rng(19);
    std::normal_distribution<double> g(0.0, sigma);
    const double a = cc.impact_corner * dt / (1.0 + cc.impact_corner * dt);
    Vec7 low = Vec7::Zero(), sr = Vec7::Zero(), shp = Vec7::Zero();
    const int kSamples = 200000;
    for (int k = 0; k < kSamples + 100; ++k) {
      Vec7 qd;
      for (int j = 0; j < 7; ++j) qd(j) = g(rng);
      observer_update(oc, o, M * qd, Vec7::Zero(), Vec7::Zero(), dt);
      low += a * (o.r - low);
      if (k < 100) continue;  // the start's transient
      sr += o.r.cwiseAbs2();
      shp += (o.r - low).cwiseAbs2();
    }
    for (int j = 0; j < 7; ++j) {
      const double er = std::sqrt(sr(j) / kSamples), ehp = std::sqrt(shp(j) / kSamples);
      EXPECT_NEAR(er / n.residual(j), 1.0, 0.02) << j << (euler ? " euler" : " trapezoid");
      EXPECT_NEAR(ehp / n.impact(j), 1.0, 0.02) << j << (euler ? " euler" : " trapezoid");
    }
    if (!euler) {
      const double K = cc.detection_gain, ap = (1 - 0.5 * K * dt) / (1 + 0.5 * K * dt),
                   gp = K / (1 + 0.5 * K * dt);
      EXPECT_NEAR(n.residual(0), gp * std::sqrt(2 / (1 + ap)) * sigma * row(0), 1e-9);
    }
  }
  EXPECT_EQ(detection_noise(cc, false, 0.0, row, dt).residual, Vec7::Zero());
  // classify(): the levels rise by noise_sigmas x the noise.
  const DetectionNoise n = detection_noise(cc, false, sigma, row, dt);
  const Vec7 zero = Vec7::Zero();
  const Classification base = classify(cc, zero, zero, zero, ContactClass::kNone);
  cc.residual_noise = n.residual;
  cc.impact_noise = n.impact;
  const Classification noisy = classify(cc, zero, zero, zero, ContactClass::kNone);
  EXPECT_LT((noisy.lower_level - base.lower_level - cc.noise_sigmas * n.residual).norm(), 1e-12);
  EXPECT_LT((noisy.upper_level - base.upper_level - cc.noise_sigmas * n.residual).norm(), 1e-12);
  EXPECT_LT((noisy.impact_level - base.impact_level - cc.noise_sigmas * n.impact).norm(), 1e-12);
  // A residual of 4 sigma above the contact level on joint 1 is below the raised levels
  // (no class); 7 sigma above the collision level is a collision.
  Vec7 r = Vec7::Zero();
  r(0) = cc.lower(0) + 4.0 * n.residual(0);
  EXPECT_EQ(classify(cc, r, zero, zero, ContactClass::kNone).contact_class, ContactClass::kNone);
  r(0) = cc.upper(0) + 7.0 * n.residual(0);
  EXPECT_EQ(classify(cc, r, zero, zero, ContactClass::kNone).contact_class,
            ContactClass::kCollision);
}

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
          const double threshold =
              c.isolation_level(link - 1) + c.isolation_fraction * e.cwiseAbs().maxCoeff();
          EXPECT_LE(found, link) << "never distal";
          if (!random) {
            EXPECT_EQ(found, link) << "pose " << pose << " link " << link << " e " << e.transpose();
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
  std::printf(
      "isolated exactly: %d / %d (largest torque on joint L); random directions with "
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

// The cone fit against a brute force over the cone (weights on a fine grid of the
// pyramid's edges and a dense radial search): never above it, and within its grid error.
TEST(CollisionIdentification, ConeLeastSquaresIsTheConstrainedMinimum) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double mu = 0.6;
  int inside = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::Matrix<double, 7, 3> A;
    for (int r = 0; r < 7; ++r)
      for (int k = 0; k < 3; ++k) A(r, k) = u(rng);
    if (trial % 4 == 1) A.col(2) = A.col(0) + A.col(1);  // rank deficient
    if (trial % 4 == 2) A.rightCols<2>().setZero();      // rank 1
    Vec7 e;
    for (int r = 0; r < 7; ++r) e(r) = u(rng);
    const Vec3 n = Vec3(u(rng), u(rng), u(rng)).normalized();
    if (trial % 2 == 0) e = A * (n + 0.3 * Vec3(u(rng), u(rng), u(rng)).cross(n));  // inside
    Vec3 F;
    const double v =
        cone_least_squares(A.transpose() * A, A.transpose() * e, e.squaredNorm(), n, mu, F);
    EXPECT_NEAR(v, (A * F - e).squaredNorm(), 1e-9) << trial;
    // F in the cone: its tangential part within mu times its normal part.
    const double fn = F.dot(n);
    EXPECT_GE(fn, -1e-12);
    EXPECT_LE((F - fn * n).norm(), mu * fn + 1e-9) << trial;
    // Brute force: directions on the pyramid (the same edges, convex combinations of
    // neighbours, and towards the axis), the best magnitude along each.
    const Vec3 t1 = n.unitOrthogonal(), t2 = n.cross(t1);
    double brute = e.squaredNorm();
    for (int k = 0; k < 8; ++k) {
      const double a0 = k * std::numbers::pi / 4, a1 = (k + 1) * std::numbers::pi / 4;
      const Vec3 d0 = n + mu * (std::cos(a0) * t1 + std::sin(a0) * t2);
      const Vec3 d1 = n + mu * (std::cos(a1) * t1 + std::sin(a1) * t2);
      for (int i = 0; i <= 40; ++i)
        for (int j = 0; j <= 40; ++j) {
          const double w = i / 40.0, s = j / 40.0;
          const Vec3 d = s * ((1 - w) * d0 + w * d1) + (1 - s) * n;
          const Vec7 Ad = A * d;
          const double g = Ad.dot(e), h = Ad.squaredNorm();
          if (g > 0 && h > 0) brute = std::min(brute, e.squaredNorm() - g * g / h);
        }
    }
    EXPECT_LE(v, brute + 1e-9) << trial;
    EXPECT_GE(v, brute - 0.02 * e.squaredNorm() - 1e-9) << trial;  // grid error only
    inside += v < 1e-12;
  }
  EXPECT_GT(inside, 50);  // the exact inside cases are found exactly
}

// A force inside the cone at a point of a link's surface, radial or tilted along the
// axis, is recovered (force, point, residual) to the fit's resolution (12 stations along
// the axis, normals in steps of a quarter of the cone's angle) where the link's joints
// fix it (links 4-7: 4 or more equations for 3 components); on the tool sphere a force
// towards its centre exactly.
TEST(CollisionIdentification, FitRecoversForceAndPointOnTheSurface) {
  double worst_res = 0.0, worst_point = 0.0;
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
    for (int link : {4, 5, 6, 7}) {
      const auto i = static_cast<std::size_t>(link - 1);
      // Station 9 of 12 (t = 7/12) of a cylinder.
      Vec3 n;
      const double t = link == 7 ? u(rng) : 7.0 / 12.0;
      const Vec3 s = surface_point(c, link, t, std::numbers::pi * u(rng), &n);
      Mat67 J;
      model::point_jacobian(ws, static_cast<model::Frame>(link - 1), s, J);
      const Vec3 n_in = -(ws.frame[i].R * n), a = ws.frame[i].R * c.shapes[i].axis;
      const Vec3 F = 30.0 * (link == 7 ? n_in : Vec3(n_in + 0.3 * u(rng) * a)).normalized();
      const Vec7 e = J.topRows<3>().transpose() * F;
      const SurfaceFit fit = fit_link_surface(c, ws, link, e);
      const Vec3 point = ws.frame[i].R * s + ws.frame[i].p;
      // The sphere exactly (the residual's square is formed as a difference, so its root
      // carries sqrt(eps) relative).
      const double tol = link == 7 ? 1e-4 : 1.0;
      EXPECT_LT(fit.residual, tol * 0.01 * e.norm()) << link;
      EXPECT_LT((fit.force - F).norm(), tol * 0.05 * F.norm()) << link;
      EXPECT_LT((fit.point - point).norm(), tol * 0.01) << link;
      worst_res = std::max(worst_res, fit.residual / e.norm());
      worst_point = std::max(worst_point, (fit.point - point).norm());
    }
  }
  std::printf("largest fit residual %.3g of |e|, point error %.3g m\n", worst_res, worst_point);
}

// Isolation by the fit (the sweep from the rule's link to 7) on synthetic tau_ext =
// -J_c^T F at random points of every link's surface with forces in the friction cone,
// radial or tilted, at several poses: the right link, or the stated ambiguity (links 2
// and 3 are one tube around joint 3's axis, joints 1-2 alone see a radial force on it and
// cannot tell where along it; the answer is 2, whose joint sees it, with ambiguous_link
// 3; a tilted force on link 3 loads joint 3 and is 3).
TEST(CollisionIsolation, FitSweepFindsTheLinkOnTheSurface) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  const CollisionConfig c{};
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::array<int, 8> total{}, right{}, right_or_ambiguous{};
  double worst_fit = 0.0;
  int unseen = 0;
  for (int pose = 0; pose < 4; ++pose) {
    Vec7 q = ready_pose();
    if (pose > 0)
      for (int j = 0; j < 7; ++j) q(j) += 0.7 * u(rng);
    model::update_kinematics(p, ws, q);
    for (int link = 1; link <= 7; ++link) {
      for (int n_try = 0; n_try < 6; ++n_try) {
        const auto i = static_cast<std::size_t>(link - 1);
        Vec3 n;
        const Vec3 s = surface_point(c, link, 0.8 * u(rng), std::numbers::pi * u(rng), &n);
        const Vec3 n_in = -(ws.frame[i].R * n);
        const double tilt = n_try % 2 == 0 ? 0.0 : 0.4;  // radial, or tilted in the cone
        const Vec3 t = n_in.unitOrthogonal();
        const Vec3 dir =
            (n_in + tilt * (std::cos(u(rng) * 3.2) * t + std::sin(u(rng) * 3.2) * n_in.cross(t)))
                .normalized();
        Mat67 J;
        model::point_jacobian(ws, static_cast<model::Frame>(link - 1), s, J);
        const Vec7 e = J.topRows<3>().transpose() * (50.0 * dir);
        IsolationSweep sw;
        if (isolate_link(e, c.isolation_level, c.isolation_fraction) == 0) {
          ++unseen;  // no joint sees it (a radial force on link 1's column): nothing to isolate
          continue;
        }
        for (int k = 0; k < 64 && !sw.done; ++k) isolation_sweep_step(c, ws, sw, e);
        ASSERT_TRUE(sw.done);
        const auto L = static_cast<std::size_t>(link);
        ++total[L];
        right[L] += sw.link == link;
        right_or_ambiguous[L] += sw.link == link || sw.ambiguous_link == link;
        // The identified force explains e up to the sample grid's spacing.
        worst_fit = std::max(worst_fit, sw.best.residual / e.norm());
      }
    }
  }
  for (int l = 1; l <= 7; ++l) {
    const auto L = static_cast<std::size_t>(l);
    std::printf("link %d: right %d / %d, right or the ambiguous link %d\n", l, right[L], total[L],
                right_or_ambiguous[L]);
  }
  std::printf("largest fit residual: %.3g of |e|; not seen by any joint: %d\n", worst_fit, unseen);
  // Radial forces on link 1's column (half of link 1's 24) and lines through joint 2's axis.
  EXPECT_LE(unseen, 16);
  EXPECT_LT(worst_fit, 0.1);
  EXPECT_EQ(right[1], total[1]);
  // The tube (issue 19 item 3): link 2 is named, link 3 when joint 3 sees the force (the
  // tilted half); a radial force on link 3 is a link-2 torque: 2, with 3 stated.
  EXPECT_GE(right[2], total[2] - 1);
  EXPECT_GE(right[3], total[3] / 2 - 1);
  for (int l = 4; l <= 7; ++l) EXPECT_GE(right[static_cast<std::size_t>(l)], 21) << l;
  for (int l = 1; l <= 7; ++l)
    EXPECT_GE(right_or_ambiguous[static_cast<std::size_t>(l)],
              total[static_cast<std::size_t>(l)] - 1)
        << l;
}

// A sweep to its decision on a fixed e (and tool sensor reading).
IsolationSweep sweep_to_decision(const CollisionConfig& c, const model::Workspace& ws,
                                 const Vec7& e, const ToolForce& tool = ToolForce{}) {
  IsolationSweep sw;
  for (int k = 0; k < 64 && !sw.done; ++k) isolation_sweep_step(c, ws, sw, e, tool);
  return sw;
}

// The tool's force sensor (issue 19 item 3): it sees every contact on the tool and none on
// links 1-6. A tool contact with the sensor's reading is the tool; the same torque with a
// sensor that saw nothing is not (another link, or no decision where none explains it;
// without the sensor the residual alone answers the tool, checked: the rule is what
// decides); a link-6 contact the sensor did not see is link 6.
TEST(CollisionIsolation, ToolForceSensorDecidesTheTool) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  const CollisionConfig c{};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int tool_total = 0, tool_by_residual = 0, wrist = 0;
  for (int pose = 0; pose < 4; ++pose) {
    Vec7 q = ready_pose();
    if (pose > 0)
      for (int j = 0; j < 7; ++j) q(j) += 0.6 * u(rng);
    model::update_kinematics(p, ws, q);
    for (int n_try = 0; n_try < 6; ++n_try) {
      // On the tool sphere, towards its centre.
      Vec3 n;
      const Vec3 s = surface_point(c, 7, u(rng), std::numbers::pi * u(rng), &n);
      Mat67 J;
      model::point_jacobian(ws, model::Frame::kLink7, s, J);
      const Vec3 F = 40.0 * (-(ws.frame[6].R * n));
      const Vec7 e = J.topRows<3>().transpose() * F;
      ++tool_total;
      tool_by_residual += sweep_to_decision(c, ws, e).link == 7;
      const IsolationSweep seen = sweep_to_decision(c, ws, e, ToolForce{true, F});
      EXPECT_EQ(seen.link, 7) << pose;
      EXPECT_EQ(seen.ambiguous_link, 0) << pose;
      EXPECT_LT(tool_force_residual(c, ws, e, F), 0.05 * e.norm());
      const IsolationSweep unseen = sweep_to_decision(c, ws, e, ToolForce{true, Vec3::Zero()});
      // Never the tool: another link, or no decision where no link explains e.
      EXPECT_LT(unseen.link, 7) << pose;
      EXPECT_NE(unseen.ambiguous_link, 7) << pose;
      // On link 6's cylinder, radial: the sensor saw nothing.
      const Vec3 s6 = surface_point(c, 6, 0.8 * u(rng), std::numbers::pi * u(rng), &n);
      model::point_jacobian(ws, model::Frame::kLink6, s6, J);
      const Vec7 e6 = J.topRows<3>().transpose() * (40.0 * (-(ws.frame[5].R * n)));
      const IsolationSweep six = sweep_to_decision(c, ws, e6, ToolForce{true, Vec3::Zero()});
      EXPECT_NE(six.link, 7) << pose;
      wrist += six.link == 6 || six.ambiguous_link == 6;
    }
  }
  std::printf(
      "tool contacts: %d / %d answered 7 by the residual alone; link 6 right or "
      "stated with the sensor: %d / %d\n",
      tool_by_residual, tool_total, wrist, tool_total);
  EXPECT_GT(tool_by_residual, tool_total / 2);  // the unseen case above is the rule's doing
  EXPECT_GE(wrist, tool_total - 2);
}

// The upper-arm tube (links 2 and 3 around joint 3's axis): a contact on link 2 never
// loads joint 3, one on link 3 does whenever its force has a component around the axis.
// A radial force on link 2 is answered 2 with 3 stated; a tilted force on link 3 (joint 3
// sees it) is 3; a radial one on link 3 is the same torque as on link 2 (2, 3 stated).
// A second pose does not tell them apart: at every pose a radial force at distance s
// along the axis gives joints 1-2 the moment s a3 x F, so the product s |F| is all they
// see, and both hypotheses fit at both poses.
TEST(CollisionIsolation, UpperArmTubeNamesTheLinkWhoseJointSeesTheForce) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  CollisionConfig c{};
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int two = 0, three_tilted = 0, three_radial = 0, total = 0, old_two = 0;
  for (int pose = 0; pose < 4; ++pose) {
    Vec7 q = ready_pose();
    if (pose > 0)
      for (int j = 0; j < 7; ++j) q(j) += 0.6 * u(rng);
    model::update_kinematics(p, ws, q);
    for (int n_try = 0; n_try < 6; ++n_try) {
      ++total;
      Vec3 n;
      Mat67 J;
      const Vec3 s2 = surface_point(c, 2, 0.8 * u(rng), std::numbers::pi * u(rng), &n);
      model::point_jacobian(ws, model::Frame::kLink2, s2, J);
      const Vec3 F2 = 50.0 * (-(ws.frame[1].R * n));
      const Vec7 e2 = J.topRows<3>().transpose() * F2;
      const IsolationSweep a = sweep_to_decision(c, ws, e2);
      two += a.link == 2 && a.ambiguous_link == 3;
      // Link 3, radial and tilted around the axis by 0.3 (inside the cone).
      const Vec3 s3 = surface_point(c, 3, 0.8 * u(rng), std::numbers::pi * u(rng), &n);
      model::point_jacobian(ws, model::Frame::kLink3, s3, J);
      const Vec3 n_in = -(ws.frame[2].R * n), ax = ws.frame[2].R * c.shapes[2].axis;
      const Vec3 around = ax.cross(n_in);
      const Vec7 e3r = J.topRows<3>().transpose() * (50.0 * n_in);
      const Vec7 e3t =
          J.topRows<3>().transpose() * (50.0 * (n_in + (u(rng) > 0 ? 0.3 : -0.3) * around));
      const IsolationSweep r = sweep_to_decision(c, ws, e3r);
      const IsolationSweep t = sweep_to_decision(c, ws, e3t);
      three_radial += r.link == 2 && r.ambiguous_link == 3;
      three_tilted += t.link == 3;
      // Without the rule, the former answer: 3 with 2 stated, for link 2 too.
      c.isolation_prefer_seen_joint = false;
      old_two += sweep_to_decision(c, ws, e2).link == 2;
      c.isolation_prefer_seen_joint = true;
      // Both hypotheses fit a link-2 contact, here and at a second pose (the tube's
      // fits do not depend on the pose).
      const double band = c.isolation_tie_fraction * e2.norm() + c.isolation_tie_level;
      EXPECT_LT(fit_link_surface(c, ws, 3, e2).residual, band) << pose;
      EXPECT_LT(fit_link_surface(c, ws, 2, e2).residual, band) << pose;
    }
  }
  std::printf(
      "tube: link 2 -> 2 (3 stated) %d / %d; link 3 tilted -> 3 %d; radial -> 2 (3 "
      "stated) %d; link 2 without the rule -> 2: %d\n",
      two, total, three_tilted, three_radial, old_two);
  EXPECT_GE(two, total - 1);
  EXPECT_GE(three_tilted, total - 1);
  EXPECT_GE(three_radial, total - 1);
  EXPECT_EQ(old_two, 0);
}

// A sweep whose best hypothesis leaves more than isolation_poor_fit (30 %) of |e| unexplained
// decides nothing: a pure moment on the wrist joints (no point force on any surface gives
// it without torque on joints 1-5) is answered by no link, while a contact on link 6 at
// the same pose is.
TEST(CollisionIsolation, TorqueNoContactExplainsDecidesNothing) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  const CollisionConfig c{};
  model::update_kinematics(p, ws, ready_pose());
  Vec7 e = Vec7::Zero();
  e(5) = -3.0;
  e(6) = 5.0;
  const IsolationSweep none = sweep_to_decision(c, ws, e);
  EXPECT_FALSE(none.done);
  EXPECT_EQ(none.link, 0);
  // The threshold is CollisionConfig's: at 1 (any fit explains at most |e|) the same
  // torque is decided.
  CollisionConfig any = c;
  any.isolation_poor_fit = 1.0;
  EXPECT_TRUE(sweep_to_decision(any, ws, e).done);
  Vec3 n;
  const Vec3 s6 = surface_point(c, 6, 0.5, 1.0, &n);
  Mat67 J;
  model::point_jacobian(ws, model::Frame::kLink6, s6, J);
  const IsolationSweep six =
      sweep_to_decision(c, ws, Vec7(J.topRows<3>().transpose() * (40.0 * (-(ws.frame[5].R * n)))));
  EXPECT_TRUE(six.done);
  EXPECT_EQ(six.link, 6);
}

// The junction of two links (the wrist: link 5's distal end meets link 6's cylinder): a
// contact the fit places within isolation_junction_distance of the neighbour's surface
// states the neighbour; in the middle of the link it does not. distance_to_surface is 0
// on a surface and the distance off it.
TEST(CollisionIsolation, ContactAtAJunctionStatesTheNeighbour) {
  const model::Params p = model::nominal_params();
  model::Workspace ws{};
  CollisionConfig c{};
  model::update_kinematics(p, ws, ready_pose());
  for (int link = 1; link <= 7; ++link) {
    const auto i = static_cast<std::size_t>(link - 1);
    Vec3 n;
    const Vec3 s = surface_point(c, link, 0.3, 1.0, &n);
    const Vec3 pw = ws.frame[i].R * s + ws.frame[i].p;
    EXPECT_LT(distance_to_surface(c, ws, link, pw), 1e-9) << link;
    EXPECT_NEAR(distance_to_surface(c, ws, link, Vec3(pw + 0.03 * (ws.frame[i].R * n))), 0.03, 1e-9)
        << link;
  }
  int junction = 0, middle = 0, off = 0;
  for (const double t : {-0.95, 0.0, 0.1, 0.95}) {  // link 4's end, the middle, the wrist
    for (const double angle : {0.5, 2.0, -1.0}) {
      Vec3 n;
      const Vec3 s = surface_point(c, 5, t, angle, &n);
      Mat67 J;
      model::point_jacobian(ws, model::Frame::kLink5, s, J);
      const Vec3 n_in = -(ws.frame[4].R * n), ax = ws.frame[4].R * c.shapes[4].axis;
      const Vec7 e = J.topRows<3>().transpose() * (40.0 * (n_in + 0.3 * ax.cross(n_in)));
      const Vec3 pw = ws.frame[4].R * s + ws.frame[4].p;
      const double d4 = distance_to_surface(c, ws, 4, pw), d6 = distance_to_surface(c, ws, 6, pw);
      const double jd = c.isolation_junction_distance;
      const IsolationSweep sw = sweep_to_decision(c, ws, e, ToolForce{true, Vec3::Zero()});
      ASSERT_TRUE(sw.done);
      EXPECT_EQ(sw.link, 5) << t << ' ' << angle;
      // Link 4's end too, though joint 5 sees the force (the rule's link is 5): a body
      // across the junction touches both.
      if (std::min(d4, d6) < 0.5 * jd) {
        ++junction;
        EXPECT_EQ(sw.ambiguous_link, d4 < d6 ? 4 : 6) << t << ' ' << angle;
        c.isolation_junction_distance = 0.0;  // the rule off: nothing stated
        off += sweep_to_decision(c, ws, e, ToolForce{true, Vec3::Zero()}).ambiguous_link != 0;
        c.isolation_junction_distance = jd;
      } else if (std::min(d4, d6) > 2.0 * jd) {
        ++middle;
        EXPECT_EQ(sw.ambiguous_link, 0) << t << ' ' << angle;
      }
    }
  }
  std::printf("link 5: %d contacts at a junction, %d in the middle\n", junction, middle);
  EXPECT_GE(junction, 2);
  EXPECT_GE(middle, 2);
  EXPECT_EQ(off, 0);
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
      // At this pose the force is in the arm's plane and only joints 2 and 4 see it:
      // link 5's more constrained hypothesis fits as well, the stated ambiguity.
      EXPECT_TRUE(rig.out.collision.link == 4 || rig.out.collision.ambiguous_link == 4);
      EXPECT_TRUE(rig.out.collision.fitted);
      EXPECT_TRUE(rig.out.status.has(Flag::kContact));
      EXPECT_FALSE(rig.out.status.has(Flag::kCollision));
    } else {
      ASSERT_GE(rig.first_collision, 0);
      EXPECT_LE(rig.first_collision - t0, 5);
    }
  }
  // Identification at the impact (the point is on link 4's axis).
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
  EXPECT_TRUE(rig.out.collision.link == 4 || rig.out.collision.ambiguous_link == 4);
  EXPECT_TRUE(rig.out.status.has(Flag::kContact));
  std::printf("impact: identified force %.3g %.3g %.3g N, fit residual %.3g\n",
              rig.out.collision.force.x(), rig.out.collision.force.y(), rig.out.collision.force.z(),
              rig.out.collision.fit_residual);
  // After 30 ms the fast residual has converged and its low pass latched at the onset
  // (2 ms in) is still small: the collision torque e is the push's (r -> -tau_ext),
  // and the identified force reproduces it. (At this pose the force is in the arm's plane: joints 2
  // and 4 only see it, and the force's two components and the point are not all identifiable;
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

// Issue 19 item 2, the velocity-window test's model term from the stated uncertainty
// (velocity_window_model()): through the firmware's own observer and window, a friction
// reversal (a step of 2 f_c at a random cycle, either sign) and an intended cosine ramp
// (amplitude up to `upper`, ramp time from intended_ramp_time to 3x, at a random cycle;
// a ramp down from a settled push is its negative) on every joint at once, M = I, delay 1: |W_j|
// never exceeds the bound P_step 2 f_c + P_ramp upper = N dt (t_F + t_W), and the aligned worst
// case (the step alone, the fastest full ramp alone) reaches it, so the bound is not loose by
// construction. And the terms' own check: P_step between the window with no observer
// lag at all (N dt) and what r can have followed by the window's end.
TEST(VelocityWindowModel, BoundsFrictionReversalsAndIntendedRamps) {
  const double dt = 1e-3;
  const CollisionConfig cc = window_config();
  const ObserverConfig oc{};  // the paper's K = 50, trapezoid
  const ModelUncertainty mu{};
  SensorModel sensors{};
  sensors.qd_noise = 1e-2;
  const VelocityWindowModel wm = velocity_window_model(cc, oc.gain, false, mu, sensors, dt);
  const double span = 5 * dt;
  for (int j = 0; j < 7; ++j) {
    EXPECT_LT(wm.step_peak(j), span) << "joint " << j + 1;
    EXPECT_GT(wm.step_peak(j), span * std::exp(-oc.gain(j) * 7 * dt)) << "joint " << j + 1;
    EXPECT_GT(wm.ramp_peak(j), 0.0);
    EXPECT_LT(wm.ramp_peak(j), 0.1 * wm.step_peak(j)) << "a ramp is not a step";
  }
  EXPECT_NEAR(wm.margin, wm.step_peak.maxCoeff() / span, 1e-15);
  // set_velocity_window_levels() writes exactly this model into a configuration, and
  // nothing with the window off.
  CollisionConfig written = cc;
  (void)set_velocity_window_levels(written, oc.gain, false, sensors, dt);
  EXPECT_EQ(written.velocity_window_torque, wm.torque);
  EXPECT_EQ(written.velocity_window_friction, wm.friction);
  EXPECT_EQ(written.velocity_window_margin, wm.margin);
  EXPECT_EQ(written.velocity_window_stop_speed, wm.stop_speed);
  CollisionConfig off{};
  (void)set_velocity_window_levels(off, oc.gain, false, sensors, dt);
  EXPECT_EQ(off.velocity_window_torque, CollisionConfig{}.velocity_window_torque);
  EXPECT_EQ(off.velocity_window_margin, CollisionConfig{}.velocity_window_margin);
  EXPECT_NEAR(wm.stop_speed, sigma_multiple(cc.false_alarms_per_hour, dt, 21) * 1e-2, 1e-12);
  const Vec7 bound = span * (wm.torque + wm.friction);
  std::mt19937_64 rng(20191);
  std::uniform_int_distribution<int> at(40, 400);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Vec7 worst = Vec7::Zero();
  for (int trial = 0; trial < 60; ++trial) {
    Vec7 step_at, step_sign, ramp_at, ramp_amp, ramp_time;
    for (int j = 0; j < 7; ++j) {
      step_at(j) = at(rng);
      step_sign(j) = unit(rng) < 0.5 ? -1.0 : 1.0;
      ramp_at(j) = at(rng);
      ramp_amp(j) = cc.upper(j) * (trial == 0 ? 1.0 : unit(rng));
      ramp_time(j) = mu.intended_ramp_time * (trial == 0 ? 1.0 : 1.0 + 2.0 * unit(rng));
    }
    MomentumObserver o{};
    observer_start(o, Mat7::Identity(), Vec7::Zero());
    VelocityWindow w{};
    Vec7 plant = Vec7::Zero(), shown = Vec7::Zero(), accel_prev = Vec7::Zero();
    for (int k = 0; k < 1600; ++k) {
      const Vec7 measured = shown;  // one cycle late
      shown = plant;
      observer_update(oc, o, measured, Vec7::Zero(), Vec7::Zero(), dt);
      Vec7 W;
      if (velocity_window_update(5, 20, 1, w, measured, accel_prev * dt, W)) {
        worst = worst.cwiseMax(W.cwiseAbs().cwiseQuotient(bound));
        for (int j = 0; j < 7; ++j)
          ASSERT_LE(std::abs(W(j)), bound(j) * (1.0 + 1e-9))
              << "trial " << trial << " cycle " << k << " joint " << j + 1;
      }
      accel_prev = o.r;
      Vec7 u;
      for (int j = 0; j < 7; ++j) {
        const double t = (k - ramp_at(j)) * dt;
        const double s = std::clamp(t / ramp_time(j), 0.0, 1.0);
        const double ramp = 0.5 - 0.5 * std::cos(std::numbers::pi * s);
        u(j) = (k >= step_at(j) ? 2.0 * mu.coulomb(j) * step_sign(j) : 0.0) + ramp_amp(j) * ramp;
      }
      plant += u * dt;
    }
  }
  // Aligned, neither term alone reaches the sum; together they come within 30 % of it
  // (the step's peak and the ramp's are some cycles apart).
  for (int j = 0; j < 7; ++j) EXPECT_GT(worst(j), 0.7) << "joint " << j + 1;
}

// The stop counters of the window's friction term (velocity_window_stops()): a joint that
// slides one way gets no friction term once N + L + 1 cycles have passed since it was
// within the stop speed of zero; a sign change or a speed within it turns the term on again
// for that long; a reset turns it on.
TEST(VelocityWindowModel, FrictionTermOnlyWhereAJointStoppedOrReversed) {
  VelocityWindow w{};
  velocity_window_reset(w);
  const Vec7 friction = (Vec7() << 1, 2, 3, 4, 5, 6, 7).finished();
  const double stop = 0.05, span = 26;
  // Joint 1 slides at 0.3 rad/s; joint 2 is stuck (0.01); joint 3 reverses at cycle 50;
  // joint 4 slides at -0.3; joints 5-7 slide at 0.06 (just above the stop speed).
  auto qd_at = [](int k) {
    Vec7 v;
    v << 0.3, 0.01, k < 50 ? 0.2 : -0.2, -0.3, 0.06, 0.06, 0.06;
    return v;
  };
  struct Expect {
    int cycle;
    std::array<bool, 7> on;
  };
  // The first cycle compares with the reset's zero velocity: every joint "stopped" then.
  const std::array<Expect, 5> table{{{0, {true, true, true, true, true, true, true}},
                                     {26, {true, true, true, true, true, true, true}},
                                     {27, {false, true, false, false, false, false, false}},
                                     {50, {false, true, true, false, false, false, false}},
                                     {77, {false, true, false, false, false, false, false}}}};
  std::size_t next = 0;
  for (int k = 0; k <= 80; ++k) {
    const Vec7 t = velocity_window_stops(w, qd_at(k), stop, friction, span);
    if (next < table.size() && table[next].cycle == k) {
      for (int j = 0; j < 7; ++j)
        EXPECT_EQ(t(j) != 0.0, table[next].on[static_cast<std::size_t>(j)])
            << "cycle " << k << " joint " << j + 1;
      for (int j = 0; j < 7; ++j) {
        if (t(j) != 0.0) {
          EXPECT_EQ(t(j), friction(j));
        }
      }
      ++next;
    }
  }
  EXPECT_EQ(next, table.size());
  velocity_window_reset(w);
  EXPECT_EQ(velocity_window_stops(w, qd_at(100), stop, friction, span), friction);
}

// In the controller on the model plant (Case II, exact sensors, no delay): an intended
// push on one joint, 0.9 of its collision level `upper`, reached with the intended ramp of
// 0.3 s and held 0.3 s, on each joint in turn. With the window's tuned t_W and s (0.2 ...
// 0.01 N m and a quarter of the margin, seed-1 tuned for noisy sensors) the window takes
// the ramps on joints 5 and 6 for impacts (20 ms into the ramp); with the whole model
// term derived from the stated uncertainty (the ramp's, the stuck joints' friction, the
// margin) no ramp is. The same torque on joint 4 in 1 ms is a collision within 5 ms
// either way. (The bound of the ramp term alone is the test above.)
TEST(VelocityWindowModel, DerivedTermPassesAnIntendedPushTheTunedOneFlags) {
  for (const bool derived : {false, true}) {
    for (int joint = 0; joint < 7; ++joint) {
      for (const double rise : {0.3, 0.001}) {
        if (rise < 0.01 && joint != 3) continue;  // the impact: on joint 4
        ImpactRig<CaseII> rig;
        rig.cfg.collision.enabled = true;
        rig.cfg.collision.reaction = CollisionReaction::kContinue;
        rig.cfg.fallback.enabled = false;
        rig.cfg.sensing.plausibility = true;
        rig.cfg.collision.velocity_window = 5;
        if (derived)
          (void)set_velocity_window_levels(rig.cfg.collision, rig.cfg.observer.gain, false,
                                           rig.cfg.sensing, Rig<CaseII>::kDt);
        rig.start();
        rig.run(300);
        EXPECT_EQ(rig.first_class, -1) << "free, at rest";
        Vec7 tau = Vec7::Zero();
        tau(joint) = 0.9 * rig.cfg.collision.upper(joint);
        rig.first_collision = -1;
        const long t0 = rig.cycle_count;
        rig.set_push(tau, rise);
        rig.run(600);
        std::printf("%s, joint %d, rise %.3f s: first collision after %ld cycles\n",
                    derived ? "derived" : "tuned", joint + 1, rise, rig.first_collision - t0);
        if (rise < 0.01) {
          ASSERT_GE(rig.first_collision, 0);
          EXPECT_LE(rig.first_collision - t0, 5);
        } else if (derived) {
          EXPECT_EQ(rig.first_collision, -1) << "joint " << joint + 1;
        } else if (joint == 4 || joint == 5) {
          EXPECT_GE(rig.first_collision, 0) << "the tuned term is below the intended ramp";
        }
      }
    }
  }
}

// The window rests while the section 5.4 fallback blends or holds (its model term is the
// task law's; on seed 2's fast motion the impedance's settling after a platform strike
// fired it 74 times with no contact): a step that it flags in the tasks is not its alarm
// in the fallback, and it tests again once the tasks are back. The residual's levels are
// set out of reach here, so that only the window could fire.
TEST(VelocityWindowModel, RestsWhileTheFallbackHolds) {
  ImpactRig<CaseII> rig;
  auto& cc = rig.cfg.collision;
  cc.enabled = true;
  cc.reaction = CollisionReaction::kContinue;
  cc.lower = Vec7::Constant(400.0);
  cc.upper = Vec7::Constant(900.0);
  cc.impact = Vec7::Constant(900.0);
  cc.velocity_window = 5;
  rig.cfg.sensing.plausibility = true;
  rig.cfg.fallback.enabled = true;  // limit 40 N m
  rig.start();
  rig.run(300);
  ASSERT_EQ(rig.first_class, -1);
  Vec7 push = Vec7::Zero();
  push(1) = 60.0;  // above the fallback's limit on joint 2, slowly (20 N m/s at most)
  rig.set_push(push, 3.0);
  rig.run(3300);
  ASSERT_GE(rig.out.fallback_blend, 1.0) << "the fallback holds";
  ASSERT_EQ(rig.first_collision, -1) << "a slow push is no window alarm";
  // A 15 N m step on joint 4 in the fallback's impedance.
  Vec7 step = push;
  step(3) = 15.0;
  rig.set_push(step, 0.001);
  for (int k = 0; k < 100; ++k) {
    rig.run(1);
    ASSERT_GT(rig.out.fallback_blend, 0.0) << k;
    ASSERT_NE(rig.out.collision.contact_class, ContactClass::kCollision) << "cycle " << k;
  }
  // Back in the tasks (the push gone, hold_time and blend_out_time passed), the window
  // flags the same step again.
  rig.set_push(Vec7::Zero(), 0.001);
  rig.run(3000);
  ASSERT_EQ(rig.out.fallback_blend, 0.0);
  rig.first_collision = -1;
  const long t0 = rig.cycle_count;
  Vec7 alone = Vec7::Zero();
  alone(3) = 15.0;
  rig.set_push(alone, 0.001);
  rig.run(100);
  ASSERT_GE(rig.first_collision, 0);
  EXPECT_LE(rig.first_collision - t0, 8);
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
    const Vec7 hold = ws.g + s.cwiseProduct(cc.hold_stiffness.cwiseProduct(anchor - q) -
                                            cc.hold_damping.cwiseProduct(qd));
    EXPECT_LT((rig.out.tau_command - hold).norm(), 1e-9) << k;
    ++hold_cycles;
  }
  Eigen::Index jm = 0;
  r_push.cwiseAbs().maxCoeff(&jm);
  std::printf(
      "reflex: %d cycles, then %d holding; moved %.3g rad (joint %d: %.3g, push "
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
  // The plant's velocity is set below without its position having moved: to the
  // plausibility check (sensing.hpp) a glitch, which it would replace. This test is about
  // the stop law on the measured velocity, so it runs without that check.
  rig.cfg.sensing.plausibility = false;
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
  std::printf(
      "stop: %d braking cycles, largest joint deceleration %.3g rad/s^2 (bound 2), "
      "final |qd| %.3g\n",
      stopping, worst, rig.plant.qd.cwiseAbs().maxCoeff());
  EXPECT_GT(stopping, 50);       // 0.4 rad/s at 2 rad/s^2: about 200 ms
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
  bad.collision.shapes[3].radius = std::nan("");
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.shapes[2].axis = Vec3(0, 2, 0);  // not a unit vector
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.friction_coefficient = 0.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  // The noise margin (issue 19): finite, non-negative, bounded.
  bad = cfg;
  bad.collision.residual_noise(1) = -1.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.impact_noise(4) = std::nan("");
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.noise_sigmas = 1e300;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.isolation_noise_sigmas = -0.5;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.false_alarms_per_hour = 0.0;  // no finite sigma multiple
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.noise_row_bound(2) = -1.0;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  // Isolation beyond the residual (issue 19 item 3).
  bad = cfg;
  bad.collision.tool_sensor_fraction = 1.0;  // every torque "explained" by any force
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.tool_sensor_fraction = std::nan("");
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.isolation_junction_distance = -0.01;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.isolation_junction_distance = 0.5;  // beyond any link's neighbourhood
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.margin_hold_cycles = -1;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.margin_hold_cycles = kMaxMarginHold + 1;  // beyond the ring
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.margin_hold_cycles = kMaxMarginHold;
  EXPECT_EQ(c.configure(bad), Status::kOk);
  bad = cfg;
  bad.collision.velocity_window = kMaxVelocityWindow + 1;  // beyond the ring
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = kMaxVelocityWindow;
  bad.collision.velocity_window_baseline = kMaxVelocityWindowBaseline + 1;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = 5;
  bad.collision.velocity_window_delay = kMaxVelocityWindowDelay + 1;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = 5;
  bad.collision.velocity_window_torque(2) = -0.1;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = 5;
  bad.collision.velocity_window_friction(6) = -0.1;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = 5;
  bad.collision.velocity_window_stop_speed = 11.0;  // beyond 10 rad/s: every joint "stopped"
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad.collision.velocity_window_stop_speed = -1e-3;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = 5;
  bad.sensing.plausibility = false;  // no model acceleration to test against
  bad.sensing.estimator = false;
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.velocity_window = kMaxVelocityWindow;
  bad.collision.velocity_window_baseline = kMaxVelocityWindowBaseline;
  bad.collision.velocity_window_delay = kMaxVelocityWindowDelay;
  EXPECT_EQ(c.configure(bad), Status::kOk);
  bad = cfg;
  bad.collision.isolation_poor_fit = 0.0;  // no fit would ever decide
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.isolation_poor_fit = 1.5;  // beyond |e|: the rule would be off
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.isolation_poor_fit = std::nan("");
  EXPECT_EQ(c.configure(bad), Status::kInvalidGain);
  bad = cfg;
  bad.collision.isolation_junction_distance = 0.0;  // off
  bad.collision.isolation_tool_sensor = false;
  EXPECT_EQ(c.configure(bad), Status::kOk);
  bad = cfg;
  bad.collision.residual_noise.setConstant(2.0);  // a stated noise is accepted
  bad.collision.impact_noise.setConstant(1.0);
  EXPECT_EQ(c.configure(bad), Status::kOk);
}

}  // namespace
}  // namespace lwrctl::firmware
