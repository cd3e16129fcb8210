#pragma once
// Collision handling on the generalized-momentum residual (issue 12; Haddadin, De Luca,
// Albu-Schaeffer, "Robot collisions: a survey on detection, isolation, and
// identification", IEEE T-RO 33(6), 2017 -- "the survey" below; De Luca et al., "Collision
// detection and safe reaction with the DLR-III lightweight manipulator arm", IROS 2006).
// docs/collisions.md has the method and the measured figures.
//
// The controller already runs the paper's observer (eq. 21, K = 50 1/s) for the
// compensation of eq. 23-25. Detection adds a second momentum observer on the same
// balance with its own, faster gain K_det (default 500 1/s), r_det -> -tau_ext with the
// first-order dynamics dr/dt = K_det (-tau_ext - r) (eq. 22 with K_det). Two signals:
//
//   r_det            the faster estimate of the external torque (contact, collision);
//   r_hp             r_det minus its own low pass at impact_corner w_c (150 1/s): a high
//                    pass on r_det, a band pass on tau_ext, K_det/(s + K_det) x
//                    s/(s + w_c): zero for a constant tau_ext (static model error, a held
//                    push), about d(tau_ext)/dt / w_c for a slow ramp (0.035 x the push
//                    for the paper's 0.3 s cosine ramps), 0.6 x the step within 2-4 ms
//                    for an impact. It separates impacts from the slow intended pushes
//                    by their frequency content (the survey's distinction of collisions
//                    from intended contacts, sec. VII) and is free of the static model
//                    error. Its own low pass (not the compensation observer) keeps it
//                    independent of the compensation's gain and resyncs.
//
//   detection: per joint, with the margin m_j = speed_margin_j |qd_j| + inertia_error
//     (|M| |qdd_cmd|)_j (the model's error grows with the speed, and with the inertia
//     torque of the commanded acceleration on that joint), contact when |r_det,j| >
//     lower_j + m_j; collision when |r_det,j| > upper_j + m_j (the two thresholds of libfranka's
//     setCollisionBehavior) or when |r_hp,j| > impact_j + m_j (an impact, also below
//     the upper level). Hysteresis: a class that was set stays at least a contact
//     until every joint is below release_fraction x both its contact and impact levels.
//   isolation and identification (the survey, sec. V-VI; the contact-point fit of
//     Manuelli and Tedrake, "Localizing external contact using proprioceptive sensors",
//     IROS 2016): on the event's collision torque e (r_det minus the low pass of r_det
//     latched at the onset of an impact, r_det for a contact), every link is a
//     hypothesis: points sampled on its collision surface (ContactShape: a cylinder or a
//     sphere in the link's DH frame), at each point the force F inside the friction cone
//     of the inward normal that minimises |J_p^T F - e| over all 7 joints (a contact on
//     link L leaves joints L+1..7 without torque, so a hypothesis proximal to the contact
//     is charged with the torque it cannot explain). The link is the most distal whose
//     best residual is within the tie band (isolation_tie_fraction |e| +
//     isolation_tie_level) of the smallest: a distal hypothesis that fits is the more
//     constrained one (a radial force on link 5 or on the tool passes through joint 5's
//     or 7's axis and leaves that joint without torque; only the force's line, which
//     joints 1-4 or 1-6 fix, tells it from link 4 or 6). Ambiguous case, stated: when
//     only joints 1-2 see the force, its line is not fixed (links 2 and 3 form one tube
//     around joint 3's axis, and a radial force on it gives joints 1-2 the same torques
//     from either link); the report then names the most proximal link in the band as
//     ambiguous_link. Beyond the residual (issue 19 item 3): the tool's force sensor
//     decides the tool (it sees a contact there and none elsewhere); of the tube, the
//     link whose joint sees the force is the answer (a contact on link 2 never loads
//     joint 3, one on link 3 does unless its force has no component around the axis), the
//     other stated; a point at the junction of two links states the neighbour. The fit covers one
//     link per cycle (a sweep of 7 cycles on e latched at its start), so the first fitted link
//     comes 7 cycles after the onset; until then `link` is isolate_link's rule (the most distal
//     joint with a significant |e_j|), which has the same ambiguity for every coaxial joint.
//   reaction (CollisionConfig::reaction), for the collision class only, latched until
//     Controller::clear_collision(): continue (the paper's behaviour: tasks held, null
//     space compliant), reflex (gravity + K_R e - D qd: the "reflex torque" of De Luca
//     2006, the arm gives way in the direction it was struck, for reflex_time, then a
//     joint impedance where it is), stop (gravity + bounded deceleration to rest, then
//     the same hold).
#include <array>
#include <cmath>
#include <cstdint>

#include "lwrctl/firmware/sensing.hpp"
#include "lwrctl/firmware/task_stack.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::firmware {

enum class ContactClass : std::uint8_t {
  kNone,
  kContact,    // between the lower and the upper level: reported, the tasks go on
  kCollision,  // above the upper level, or an impact: the reaction acts
};

enum class CollisionReaction : std::uint8_t {
  kContinue,  // report only: tasks held, null space compliant (the paper)
  kReflex,    // gravity + K_R e - D qd for reflex_time, then joint-impedance hold
  kStop,      // gravity + deceleration bounded by stop_deceleration, then hold
};

// A link's collision surface in its DH frame: a cylinder (centre, unit axis, half length,
// radius) or, with half_length 0, a sphere (centre, radius).
struct ContactShape {
  Vec3 center = Vec3::Zero();
  Vec3 axis = Vec3::UnitZ();
  double half_length = 0.0;
  double radius = 0.0;
};

struct CollisionConfig {
  // Off by default (step() then does no collision work at all). The levels below are
  // the ones of the randomized impact study of docs/collisions.md on the Bullet plant
  // (nominal model, +-10 % masses, friction, the paper's pushes, fast free motion).
  bool enabled = false;
  // Levels on |r_det| per joint [N m]: contact (lower) and collision (upper). Above the
  // paper's pushes (up to ~12 N m) and the gravity error of a +-10 % mass mismatch.
  Vec7 lower = (Vec7() << 3, 3, 2, 2, 1, 0.5, 0.5).finished();
  Vec7 upper = (Vec7() << 25, 25, 15, 15, 8, 4, 4).finished();
  // Level on |r_hp| per joint [N m]: an impact. Tuned on seed 1; below the bound
  // derive_detection_levels() gives from the stated friction and intended ramps (1.44,
  // 1.44, 0.87, 0.87, 0.39, 0.25, 0.20), which detected fewer impacts within 5 ms on the
  // same seed (docs/collisions.md, "Levels from the stated uncertainty"): not the default.
  Vec7 impact = (Vec7() << 0.8, 0.8, 0.5, 0.5, 0.25, 0.15, 0.15).finished();
  // Added to every level per rad/s of joint speed [N m s/rad].
  Vec7 speed_margin = (Vec7() << 1.0, 1.0, 0.5, 0.5, 0.2, 0.1, 0.1).finished();
  // Added to joint j's levels: this fraction of (|M| |qdd_cmd|)_j, the inertia torque on
  // joint j of the commanded joint acceleration qdd_cmd = M^-1 (tau - C qd - g) of the
  // last cycle (elementwise absolute values: the bound of a relative error of M's
  // entries). A mass error of the model shows in r as that share of the inertia
  // torque; per joint, so that a fast wrist does not raise the shoulder's levels; and
  // commanded, so that an impact's own acceleration does not raise them.
  double inertia_error = 0.1;
  // The margin is the smallest of the last margin_hold_cycles + 1 cycles' (held_margin()
  // below: an impact must not raise the margin it is measured against); 0..8. Off (0) by
  // default: at 4 it detected 1 % more of the 20 N impacts on links 2-7 but let a fast
  // motion's rising model error through once on an untuned seed (docs/collisions.md,
  // "Why impacts reaching 20 N were missed").
  int margin_hold_cycles = 0;
  // The velocity-window impact test (issue 19; velocity_window_update() below,
  // docs/collisions.md "The velocity-window test"): the window N in cycles, 0 off (the
  // default), 1..kMaxVelocityWindow; and the sensor delay D in cycles it aligns the model's
  // acceleration with (0..kMaxVelocityWindowDelay: the measured qd lags the plant by D).
  int velocity_window = 0;
  int velocity_window_delay = 0;
  // The baseline L in cycles (0..kMaxVelocityWindowBaseline; 0: none): the innovation of the
  // L cycles before the window, scaled to N cycles, is subtracted (velocity_window_update()).
  int velocity_window_baseline = 20;
  // The torque the model may miss over the window per joint [N m] (t_W,
  // velocity_window_update()): the change of the unmodelled torque within N + L cycles that
  // the baseline does not remove; and the share of the levels' margin m (level_margin():
  // Coriolis error per rad/s, inertia error) the window's level takes. Both tuned on seed 1
  // (t_W a tenth of the sensing check's unmodelled_torque, a quarter of m; at a tenth of m
  // or none, fast motion and Cases I-III alarmed there): docs/collisions.md.
  Vec7 velocity_window_torque = (Vec7() << 0.2, 0.2, 0.1, 0.1, 0.02, 0.01, 0.01).finished();
  double velocity_window_margin = 0.25;
  // A Coulomb reversal's share of the window's model term per joint [N m] (t_F; zero in
  // the tuned configuration, whose t_W holds it), added for joint j only while its checked
  // velocity has come within velocity_window_stop_speed [rad/s] of zero or changed sign in
  // the last N + L + 1 cycles (velocity_window_stops()): Coulomb friction with stiction
  // changes as a step only where a joint stops or is stuck; while it slides one way it is
  // constant, and the baseline removes it. velocity_window_model() derives both.
  Vec7 velocity_window_friction = Vec7::Zero();
  double velocity_window_stop_speed = 0.0;
  // No class for this long after start() [s]: the static model error appears as a step
  // in r_det at the start and would look like an impact.
  double startup_blanking = 0.05;
  // Sensor noise (issue 19): the standard deviations of r_det and r_hp per joint that the
  // stated white qd noise of the sensor model gives through the detection observer and
  // the high pass (detection_noise() below) [N m]; noise_sigmas of them are added to the
  // levels (the contact and collision levels get residual_noise, the impact level
  // impact_noise; the isolation rule's level isolation_noise_sigmas x residual_noise,
  // isolation_levels()). Zero: exact sensors; set_noise_levels() derives them.
  Vec7 residual_noise = Vec7::Zero();
  Vec7 impact_noise = Vec7::Zero();
  // The stated false-alarm target [false collision alarms per hour of operation] and the
  // sigma multiple it gives (sigma_multiple(): 6.0 at 0.1 per hour, 1 ms, 14 signals; the
  // former 5.5 was chosen by hand). derive_detection_levels() sets noise_sigmas from it.
  double false_alarms_per_hour = 0.1;
  double noise_sigmas = 6.0;
  // The |M_j,:| bound residual_noise and impact_noise were derived with (detection_noise()'s
  // inertia_row_norm). Nonzero: each cycle the noise terms of joint j are scaled by
  // min(1, |M_j,:|(q) / noise_row_bound_j), the noise at the arm's pose instead of its bound
  // over the joint range (sigma is G sigma_qd |M_j,:| at every pose; M changes slowly
  // against K_det). Zero (default): the bound.
  Vec7 noise_row_bound = Vec7::Zero();
  double isolation_noise_sigmas = 3.0;
  double release_fraction = 0.5;  // hysteresis of the classes, in (0, 1)
  // The rule of isolate_link, until the first fit: joint j is significant when |e_j| >
  // isolation_level_j + isolation_fraction x max_k |e_k| (the relative part covers the
  // inertia error of a mass mismatch, which grows with the impact).
  Vec7 isolation_level = (Vec7() << 0.3, 0.3, 0.2, 0.2, 0.1, 0.05, 0.05).finished();
  double isolation_fraction = 0.02;
  double detection_gain = 500.0;  // K_det [1/s]
  double impact_corner = 150.0;   // w_c of r_hp [1/s], below K_det
  CollisionReaction reaction = CollisionReaction::kReflex;
  Vec7 reflex_gain = Vec7::Constant(1.0);      // K_R
  double reflex_time = 0.2;                    // [s], then hold
  double stop_deceleration = 5.0;              // [rad/s^2] per joint
  Vec7 hold_stiffness = Vec7::Constant(50.0);  // joint impedance after reflex / stop
  // Also the reflex's D; about twice the fallback's, so that the hold settles within ~1 s
  // from the speed the reflex leaves.
  Vec7 hold_damping = (Vec7() << 12, 12, 6, 6, 2, 1.5, 0.4).finished();
  // Isolation by fit: the tie band of the residuals [fraction of |e|, N m] and the
  // friction coefficient of the contact's cone (a pyramid of kConeEdges edges inscribed
  // in it); above the plant's 0.5, so that a force at the edge of the cone still fits.
  double isolation_tie_fraction = 0.004;
  double isolation_tie_level = 0.05;
  // Stations of a cylinder fitted per cycle (of kCylinderStations): the fit's cost per
  // cycle against the time to the first fitted link (docs/collisions.md, "Cost").
  int isolation_stations_per_cycle = 3;
  double friction_coefficient = 0.6;
  // Isolation beyond the residual (issue 19 item 3; docs/collisions.md, "Isolation
  // beyond the residual"). The tool's force sensor sits between the flange and the tool:
  // it sees every contact on the tool (link 7's surface) and none on links 1-6. With it
  // (isolation_tool_sensor), the tool is the answer when the sensed accidental force F_s
  // explains e, and no hypothesis otherwise: |F_s| >= (1 - f) |F_fit| (F_fit the tool
  // hypothesis' force) and cos(J_tool^T F_s, e) >= 1 - f, f = tool_sensor_fraction.
  bool isolation_tool_sensor = true;
  double tool_sensor_fraction = 0.3;
  // A hypothesis on a link coaxial with its joint (links 3, 5, the tool) whose joint sees
  // nothing fits only with a force without any component around that axis (the friction
  // of a contact gives it one unless its slip is exactly axial). When a proximal link's
  // hypothesis whose own joint does see the force fits as well, that link is the answer
  // and the coaxial one the stated alternative (links 2 and 3: the upper-arm tube).
  bool isolation_prefer_seen_joint = true;
  // A contact point the fit places within this distance of a neighbouring link's surface
  // (link +- 1, the elbow, the wrist) is at the junction of the two: the fit's point
  // resolution (stations about 17 mm apart, median error 8 mm) cannot tell on which side,
  // and a body may touch both. The neighbour is then the stated ambiguous_link [m]; 0 off.
  double isolation_junction_distance = 0.02;
  // A sweep whose best hypothesis leaves more than this share of |e| unexplained decides
  // nothing (isolation_sweep_step; the next sweep starts on a later e): a right fit leaves
  // a few per cent (the force errors of docs/collisions.md); 0.2 and 0.3 gave the same
  // answers on tuning seed 1. In (0, 1]; 1 decides on any fit (|J^T 0 - e| = |e|).
  double isolation_poor_fit = 0.3;
  // Collision surfaces, in each link's DH frame: the plant's geometry (model/lwr4.json:
  // each link a cylinder of its radius and length centred on its centre of mass along its
  // principal axis; link 7 the tool sphere, 5 mm, at the tip). Checked against the Bullet
  // plant's shapes by the simulation's tests.
  std::array<ContactShape, 7> shapes{
      ContactShape{Vec3(0, -0.10025, 0), Vec3::UnitY(), 0.10025, 0.06},
      ContactShape{Vec3(0, 0, 0.1), Vec3::UnitZ(), 0.1, 0.06},
      ContactShape{Vec3(0, 0.1, 0), Vec3::UnitY(), 0.1, 0.06},
      ContactShape{Vec3(0, 0, 0.1), Vec3::UnitZ(), 0.1, 0.06},
      ContactShape{Vec3(0, -0.095, 0), Vec3::UnitY(), 0.095, 0.055},
      ContactShape{Vec3(0, 0, 0), Vec3::UnitZ(), 0.05, 0.05},
      ContactShape{Vec3(0, 0, 0.04), Vec3::UnitZ(), 0.0, 0.005}};
};

// The fit on a cylinder: kCylinderStations stations along its axis (bin centres), at each
// the force through the axis, then kContactAngles contact normals around that force's
// direction across the axis (within the friction cone's angle) and the cone fit there.
inline constexpr int kCylinderStations = 12;
inline constexpr int kContactAngles = 5;
inline constexpr int kConeEdges = 8;

// What the pipeline reports every cycle (Output::collision); all zero when disabled.
struct CollisionReport {
  ContactClass contact_class = ContactClass::kNone;
  bool impact = false;    // the impact level is exceeded this cycle
  bool reacting = false;  // the latched reaction is acting (collision class seen)
  std::uint8_t link = 0;  // isolated contact link 1..7, 0 = none
  // The most proximal link whose fit is also in the tie band, if it is not `link`
  // (the stated ambiguity); 0 otherwise.
  std::uint8_t ambiguous_link = 0;
  bool fitted = false;                  // link, force and point are from a completed fit
  double fit_age = 0.0;                 // [s] since the collision torque that fit explains
  Vec3 force = Vec3::Zero();            // identified contact force on the robot, base frame [N]
  Vec3 point = Vec3::Zero();            // identified contact point, base frame [m]
  double fit_residual = 0.0;            // |J_p^T F - e| over the 7 joints [N m]
  double time_since_detection = 0.0;    // [s] since the class left kNone (0 without)
  Vec7 torque = Vec7::Zero();           // the event's collision torque e (0 without)
  Vec7 residual = Vec7::Zero();         // r_det (-> -tau_ext, like Output::residual)
  Vec7 impact_residual = Vec7::Zero();  // r_hp = r_det - its low pass
  Vec7 lower_level = Vec7::Zero();      // this cycle's levels per joint [N m]
  Vec7 upper_level = Vec7::Zero();
  Vec7 impact_level = Vec7::Zero();
};

// Classification of one cycle (pure); `previous` is the class of the last cycle.
struct Classification {
  ContactClass contact_class = ContactClass::kNone;
  bool impact = false;
  Vec7 lower_level = Vec7::Zero();
  Vec7 upper_level = Vec7::Zero();
  Vec7 impact_level = Vec7::Zero();
};

// The margin of the levels per joint: m_j = speed_margin_j |qd_j| + inertia_error
// (|M| |qdd_cmd|)_j [N m]; `inertia_torque`: |M| |qdd_cmd| per joint (0 in pure tests).
[[nodiscard]] inline Vec7 level_margin(const CollisionConfig& c, const Vec7& qd,
                                       const Vec7& inertia_torque) noexcept {
  return c.speed_margin.cwiseProduct(qd.cwiseAbs()) + c.inertia_error * inertia_torque;
}

// The margin the levels use: the smallest of the last margin_hold_cycles + 1 cycles'
// (issue 19). An impact raises the margin's inputs itself within a cycle or two: the
// speed it imparts and the controller's answer to it (the task law fights the
// deflection, so qdd_cmd and its inertia torque grow with the blow). The margin then
// chased the impact's own r_hp (on link 1-2 impacts the impact level rose from 1.0 to
// 2.9 N m within 8 ms, docs/collisions.md "Why impacts were missed"). The minimum keeps
// the margin of the motion before the onset for that long; a margin that falls does so at
// once. What the hold costs: a margin that rises (a faster motion) takes effect
// margin_hold_cycles later, while the model error it covers reaches r_hp only through
// K_det's pole (2 ms at 500 1/s) as well.
inline constexpr int kMaxMarginHold = 8;
struct MarginHold {
  std::array<Vec7, kMaxMarginHold + 1> past{};  // a ring of the last margins
  int next = 0;
  int count = 0;  // filled entries
};
[[nodiscard]] inline Vec7 held_margin(const CollisionConfig& c, MarginHold& h,
                                      const Vec7& margin) noexcept {
  if (c.margin_hold_cycles == 0) return margin;  // off: no ring to keep (the free cycle's cost)
  const int n = c.margin_hold_cycles + 1;
  h.past[static_cast<std::size_t>(h.next)] = margin;
  h.next = (h.next + 1) % n;
  if (h.count < n) ++h.count;
  Vec7 m = margin;
  for (int i = 0; i < h.count; ++i) m = m.cwiseMin(h.past[static_cast<std::size_t>(i)]);
  return m;
}

// The velocity-window impact test (issue 19; docs/collisions.md "The velocity-window
// test"). The sensing check predicts every cycle the model acceleration of the coming
// interval, a_k = M^-1 (tau_k + r_k - C qd - g - J_f^T f_f) (sensing_predict(), r the
// paper's K = 50 observer: the static model error and a push it has followed). Over a
// window of N cycles the checked velocities change by what the model says plus what it
// does not (an impact):
//   W_k = qd_k - qd_(k-N) - sum_(i=k-N+1..k) a_(i-1-D) dt
// (D the sensor delay: the measured qd lags the plant by D cycles, so the change of the
// last N measurements is that of the plant D cycles earlier). An external torque tau_ext
// adds (M^-1 int tau_ext dt)_j on every joint, the wrist's too when the arm is struck on
// links 2-4 (inertial coupling). White qd noise adds n_k - n_(k-N) and, through r inside
// a, a little more: its standard deviation per joint is sigma_qd x G_W, G_W about sqrt 2
// and independent of M (velocity_window_noise(); the residual r_det's noise is K_det M
// times larger in torque). Per joint the test is
//   |W_j| > z sigma_W,j + N dt (|M^-1| (t_W + s m))_j
// with t_W = velocity_window_torque (the torque the model may miss: friction, a change of
// the external torque the slow observer has not followed; the sensing check's
// unmodelled_torque is the per-cycle bound of the same) and m the levels' margin
// (level_margin(): the Coriolis error per rad/s and the
// inertia error of a mass mismatch; a share of it, velocity_window_margin), both in
// acceleration through |M^-1|; z from the
// stated false-alarm target by the union bound over 21 signals per cycle (the 14 of
// derive_detection_levels() and these 7). A firing test is an impact (collision class).
inline constexpr int kMaxVelocityWindow = 8;
inline constexpr int kMaxVelocityWindowBaseline = 32;
inline constexpr int kMaxVelocityWindowDelay = 3;
inline constexpr int kVelocityWindowSignals = 21;  // the union bound's signals with the test
struct VelocityWindow {
  static constexpr int kRing = kMaxVelocityWindow + kMaxVelocityWindowBaseline + 1;
  static constexpr int kDelayRing = kMaxVelocityWindowDelay + 1;
  // C_k = qd_k - S_(k-D), S_k = sum_(i<=k) a_(i-1) dt: W_k = C_k - C_(k-N) (one subtraction
  // per window, whatever N and L).
  std::array<Vec7, kRing> unexplained{};     // C of the last cycles
  std::array<Vec7, kDelayRing> predicted{};  // S of the last D + 1 cycles
  Vec7 sum = Vec7::Zero();                   // S_k
  // velocity_window_stops(): per joint the cycles since its velocity was last within the
  // stop speed of zero or changed sign, and the last cycle's velocity.
  Vec7 since_stop = Vec7::Zero();
  Vec7 qd_last = Vec7::Zero();
  int next = 0, next_delay = 0;  // the slots of the coming cycle
  int count = 0;                 // cycles pushed since the reset
};
inline void velocity_window_reset(VelocityWindow& w) noexcept {
  w.next = 0;
  w.next_delay = 0;
  w.count = 0;
  w.sum.setZero();
  w.since_stop.setZero();  // as if every joint had just stopped: the friction term on
  w.qd_last.setZero();
}
// One cycle of the stop counters, and the friction term t_F (velocity_window_friction) of
// the joints that stopped or were stuck within the last `span` cycles (N + L + 1), zero for
// those that slid one way throughout.
[[nodiscard]] inline Vec7 velocity_window_stops(VelocityWindow& w, const Vec7& qd,
                                                double stop_speed, const Vec7& friction,
                                                double span) noexcept {
  // Per joint in scalars: the Eigen select form cost about 160 instructions a cycle.
  Vec7 out;
  for (int j = 0; j < 7; ++j) {
    const double v = qd(j);
    const bool stopped = std::abs(v) <= stop_speed || v * w.qd_last(j) <= 0.0;
    w.since_stop(j) = stopped ? 0.0 : w.since_stop(j) + 1.0;
    out(j) = w.since_stop(j) <= span ? friction(j) : 0.0;
  }
  w.qd_last = qd;
  return out;
}
// One cycle: pushes qd_k and a_(k-1) dt, and writes the test's innovation into `innovation`
// once the window, the baseline and the delay are filled (returns false before: no test).
// baseline L > 0: the window's innovation less N/L times that of the L cycles before it,
// W'_k = W_k - (N/L) (C_(k-N) - C_(k-N-L)): an unmodelled acceleration that is constant
// over N + L cycles (a static model error the slow observer has not absorbed yet, the lag
// of an intended push's ramp behind it, steady friction) cancels; an impact's onset
// inside the window does not. L = 0: W_k.
[[nodiscard]] inline bool velocity_window_update(int window, int baseline, int delay,
                                                 VelocityWindow& w, const Vec7& qd,
                                                 const Vec7& accel_dt, Vec7& innovation) noexcept {
  constexpr int R = VelocityWindow::kRing;
  constexpr int RD = VelocityWindow::kDelayRing;
  w.sum += accel_dt;
  w.predicted[static_cast<std::size_t>(w.next_delay)] = w.sum;
  const Vec7& delayed = w.predicted[static_cast<std::size_t>((w.next_delay - delay + RD) % RD)];
  w.next_delay = (w.next_delay + 1) % RD;
  const int k = w.next;
  // Before D cycles have passed S_(k-D) is that of the reset (zero): no test then.
  w.unexplained[static_cast<std::size_t>(k)] = qd - (w.count >= delay ? delayed : Vec7::Zero());
  w.next = (k + 1) % R;
  if (w.count < R + RD) ++w.count;
  if (w.count < window + baseline + delay + 1) return false;
  const auto at = [&](int back) { return static_cast<std::size_t>((k - back + 2 * R) % R); };
  const std::size_t start = at(window);
  innovation = w.unexplained[static_cast<std::size_t>(k)] - w.unexplained[start];
  if (baseline > 0) {
    const std::size_t before = at(window + baseline);
    const double f = static_cast<double>(window) / static_cast<double>(baseline);
    innovation -= f * (w.unexplained[start] - w.unexplained[before]);
  }
  return true;
}
// The test's level per joint (above): z sigma_W + N dt |M^-1| (t_W + t_F' + s m); `sigmas`
// z, `noise` sigma_W (velocity_window_noise()), `inverse_inertia_abs` |M^-1| (the sensing
// check's, SensingState::inverse_inertia_abs), `margin` m, `friction` t_F' the friction
// term of the joints that may have reversed (velocity_window_stops()).
[[nodiscard]] inline Vec7 velocity_window_level(const CollisionConfig& c, double sigmas,
                                                const Vec7& noise, const Mat7& inverse_inertia_abs,
                                                const Vec7& margin, const Vec7& friction,
                                                double dt) noexcept {
  const double span = static_cast<double>(c.velocity_window) * dt;
  return sigmas * noise + span * (inverse_inertia_abs * Vec7(c.velocity_window_torque + friction +
                                                             c.velocity_window_margin * margin));
}
// sigma_W per joint (the test's noise, above) for white qd noise of standard deviation
// qd_noise: the impulse response of W to one noise sample, through the paper's observer
// (gain `main_gain`, Euler or the trapezoid: its r enters a; per joint K_j, exact when
// M^-1 K M = K, i.e. one gain on every joint as configured), summed in squares. The noise the
// torque law takes from qd (its damping) enters a and the plant alike and cancels in W; neglected:
// the noise of C qd and g through q and qd.
[[nodiscard]] Vec7 velocity_window_noise(const Vec7& main_gain, bool euler_observer, int window,
                                         int baseline, int delay, double qd_noise,
                                         double dt) noexcept;

// Classification of one cycle on a given margin (level_margin(), held_margin()) and given
// noise standard deviations of r_det and r_hp per joint.
[[nodiscard]] inline Classification classify_on_margin(const CollisionConfig& c, const Vec7& r_det,
                                                       const Vec7& r_hp, const Vec7& m,
                                                       ContactClass previous,
                                                       const Vec7& residual_noise,
                                                       const Vec7& impact_noise) noexcept {
  Classification out;
  const Vec7 noise = c.noise_sigmas * residual_noise;
  out.lower_level = c.lower + m + noise;
  out.upper_level = c.upper + m + noise;
  out.impact_level = c.impact + m + c.noise_sigmas * impact_noise;
  // Each test over the joints at once; the release test (hysteresis) only where it can
  // decide, after an event and below the levels (the free cycle's cost, issue 23).
  const Vec7 a = r_det.cwiseAbs();
  const Vec7 h = r_hp.cwiseAbs();
  const bool collision = (a.array() > out.upper_level.array()).any();
  out.impact = (h.array() > out.impact_level.array()).any();
  if (collision || out.impact) {
    out.contact_class = ContactClass::kCollision;
  } else if ((a.array() > out.lower_level.array()).any()) {
    out.contact_class = ContactClass::kContact;
  } else if (previous != ContactClass::kNone &&
             ((a.array() > c.release_fraction * out.lower_level.array()) ||
              (h.array() > c.release_fraction * out.impact_level.array()))
                 .any()) {
    out.contact_class = ContactClass::kContact;  // holding: not yet below the release levels
  }
  return out;
}
// The same with the configured noise (residual_noise, impact_noise).
[[nodiscard]] inline Classification classify_on_margin(const CollisionConfig& c, const Vec7& r_det,
                                                       const Vec7& r_hp, const Vec7& m,
                                                       ContactClass previous) noexcept {
  return classify_on_margin(c, r_det, r_hp, m, previous, c.residual_noise, c.impact_noise);
}
// The noise scale of noise_row_bound at the pose of M: min(1, |M_j,:| / bound_j), 1 where
// the bound is 0.
[[nodiscard]] inline Vec7 noise_pose_scale(const CollisionConfig& c, const Mat7& M) noexcept {
  Vec7 s = Vec7::Ones();
  for (int j = 0; j < 7; ++j)
    if (c.noise_row_bound(j) > 0.0) s(j) = std::min(1.0, M.row(j).norm() / c.noise_row_bound(j));
  return s;
}

// The same on this cycle's margin (no hold).
[[nodiscard]] inline Classification classify(const CollisionConfig& c, const Vec7& r_det,
                                             const Vec7& r_hp, const Vec7& qd,
                                             ContactClass previous,
                                             const Vec7& inertia_torque = Vec7::Zero()) noexcept {
  return classify_on_margin(c, r_det, r_hp, level_margin(c, qd, inertia_torque), previous);
}

// The noise of the detection signals from the stated sensor model (issue 19;
// docs/collisions.md, "Sensor noise"). White qd noise of standard deviation sigma_qd on
// every joint puts M sigma_qd into the momentum p = M qd, and p enters r_det through
// K_det: the discrete observer (observer.hpp) is r_k = a r_(k-1) + g (p_k - p_(k-1)) +
// (terms of tau and b) with a = (1 - K dt/2)/(1 + K dt/2), g = K/(1 + K dt/2) for the
// trapezoid (a = 1 - K dt, g = K for Euler), so r_det's noise on joint j is
// G_r sigma_qd |M_j,:| with G_r^2 the sum of the squared impulse response of
// g (1 - z^-1)/(1 - a z^-1) (= g^2 2/(1 + a)), and r_hp's G_hp the same through the
// high pass of r_hp as well (summed here over the impulse response). q noise and
// quantization enter only through M(q), C and g(q): below 1e-2 N m for q noise of
// 1e-4 rad (|dg/dq| < 50 N m/rad, integrated with gain g dt), neglected.
// euler_observer: the observer's discretization is Euler (ObserverDiscretization::kEuler),
// else the trapezoid. `inertia_row_norm`: a bound of |M_j,:| (2-norm of row j of M) over the motion
// [kg m^2].
//
// With the velocity estimator (SensorModel::estimator, sensing.hpp) the observer's momentum
// is M qd^, qd^ the filter's estimate. Joint i's white measurement noise, of q (sigma_q =
// measured_position_sigma()) and of qd (sigma_qd), reaches qd^_i through the filter's
// steady-state error recursion e_k = (I - K) F e_(k-1) + K n_k (e = x^ - x, K the gains of
// both channels, F = [1 dt; 0 1]): its impulse response, per channel, is fed through r_det
// and r_hp as above, so G_r,i^2 = sum of the squares of both channels' responses, each times
// its variance (sigma_qd = 1 in G). Row j of M mixes the joints' filtered noises: sigma_j^2
// = |M_j,:|^2 sum_i w_ji G_i^2 with w_ji = M_ji^2 / |M_j,:|^2 (EstimatorNoise::row_weights,
// at the inertia the gains were computed at; every row sums to 1). Neglected: the noise the
// filter's prediction takes from the measured state through the model acceleration
// (M^-1 (r - C qd - g) dt per cycle, r the slow eq. 21 observer's), and the rejected channels
// (the check replaces a sample only beyond gate_sigmas sigma).
struct EstimatorNoise {
  EstimatorGains gains{};               // estimator_gains() as configure() computes them
  double q_sigma = 0.0;                 // measured_position_sigma() [rad]
  Mat7 row_weights = Mat7::Identity();  // w_ji above
};
// The filter of a configuration's sensor model at the inertia M (M_factor its factor): the
// gains of configure() when M is the inertia at null_space.q_d.
[[nodiscard]] EstimatorNoise estimator_noise(const SensorModel& sensors, const Mat7& M,
                                             const Cholesky<7>& M_factor, double dt) noexcept;
struct DetectionNoise {
  Vec7 residual = Vec7::Zero();  // sigma of r_det per joint [N m]
  Vec7 impact = Vec7::Zero();    // sigma of r_hp per joint [N m]
};
// `estimator` null (or pass-through gains): the measured qd reaches the observer.
[[nodiscard]] DetectionNoise detection_noise(const CollisionConfig& cc, bool euler_observer,
                                             double qd_noise, const Vec7& inertia_row_norm,
                                             double dt,
                                             const EstimatorNoise* estimator = nullptr) noexcept;

// The levels derived from the stated uncertainty (issue 19 item 2; docs/collisions.md,
// "Levels from the stated uncertainty"), instead of from one seed's runs. Per joint j:
//
//   impact level  = impact_model_j + z sigma_hp,j   (+ the per-cycle margin m_j)
//   contact/collision level = lower_j / upper_j + z sigma_r,j  (+ m_j)
//
// sigma_r, sigma_hp: detection_noise() of the stated sensor model (white qd noise through
// the discrete eq. 21 observer with K_det and r_hp's high pass). z: the sigma multiple of
// the stated false-alarm target R [false collision alarms per hour of operation] by the
// union bound over the 14 tested signals (|r_det,j| against the collision level, |r_hp,j|
// against the impact level) in every cycle: P(|N(0,1)| > z) = R dt / (3600 s x 14)
// (sigma_multiple()). The union bound is an upper bound of the alarm rate whatever the
// correlation of the samples (r_hp's noise is correlated over a few cycles, so the true rate
// is lower). impact_model: the model-uncertainty bound of r_hp, with r_hp's band pass
// K_det/(s + K_det) x s/(s + w_c) in its discrete form: a Coulomb reversal (a step of 2 c_j)
// passes its step response's peak P_step (0.57 at 500 and 150 1/s, 1 ms; 0.60 in continuous
// time), an intended contact
// torque below the collision level upper_j, ramped up no faster than a cosine over
// intended_ramp_time T_r (the paper's pushes: 0.3 s), passes at most
// H_ramp pi upper_j / (2 T_r) (H_ramp the band pass's steady answer to a unit ramp,
// 1/w_c): impact_model_j = 2 P_step c_j + H_ramp pi upper_j / (2 T_r). The mass error
// (mass_fraction) is the per-cycle inertia margin (inertia_error = mass_fraction x
// |M| |qdd_cmd|) and the viscous friction v_j the speed margin's share
// (viscous_speed_margin, v_j |qd_j| in r_det). q noise and quantization enter only through
// M(q), C and g(q) (below 1e-2 N m at 1e-4 rad), a sensor delay of d cycles only through the
// change of the inertia torque over d dt (inside the inertia margin): neglected.
struct ModelUncertainty {
  double mass_fraction = 0.1;  // relative error of the model's masses and inertias
  // Unmodelled friction per joint: Coulomb [N m] and viscous [N m s/rad] bounds (the
  // collision study's friction, sim_host collision_study.cpp kFriction).
  Vec7 coulomb = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05).finished();
  Vec7 viscous = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05).finished();
  double intended_ramp_time = 0.3;  // [s] the fastest intended contact's cosine ramp
};
struct DetectionLevels {
  double sigmas = 0.0;                       // z
  DetectionNoise noise{};                    // sigma_r, sigma_hp per joint [N m]
  double step_peak = 0.0;                    // P_step
  double ramp_gain = 0.0;                    // H_ramp [s]
  Vec7 impact_model = Vec7::Zero();          // the model-uncertainty bound of r_hp [N m]
  Vec7 viscous_speed_margin = Vec7::Zero();  // [N m s/rad]
  double inertia_error = 0.0;
  // The impact level at rest (no margin): model bound + z sigma_hp.
  [[nodiscard]] Vec7 impact_level() const noexcept { return impact_model + sigmas * noise.impact; }
};
// z with P(|N(0,1)| > z) = false_alarms_per_hour dt / (3600 s x signals), by bisection on
// std::erfc over [0, 20] (20: the largest multiple configure() accepts; also the answer for
// a rate <= 0 or a probability below erfc(20/sqrt 2)).
[[nodiscard]] double sigma_multiple(double false_alarms_per_hour, double dt, int signals) noexcept;
// The derivation above; `inertia_row_norm` a bound of |M_j,:| over the motion (as
// detection_noise()), `euler_observer` the observer's discretization, `estimator` the
// velocity estimator's filter when sensors.estimator is on (detection_noise()).
[[nodiscard]] DetectionLevels derive_detection_levels(
    const CollisionConfig& cc, const SensorModel& sensors, const ModelUncertainty& model,
    bool euler_observer, const Vec7& inertia_row_norm, double dt,
    const EstimatorNoise* estimator = nullptr) noexcept;

// The velocity-window test's model bound from the stated uncertainty (issue 19 item 2;
// docs/collisions.md "The velocity-window test"), in place of t_W and s tuned on a seed.
// W answers an unmodelled torque u on joint j by (M^-1 int (u - r) dt) minus its baseline,
// r the paper's observer following u (per joint, M = I: exact for one gain on every
// joint). Simulated through the firmware's own observer and velocity_window_update(), with
// the sensor delay, from a standstill:
//   P_step,j = max_k |W_k| for a unit step of u (a Coulomb reversal, 2 f_c; and the levels'
//              margin m, the Coriolis and inertia error, taken as able to change as a step),
//   P_ramp,j = the same for a unit cosine ramp over intended_ramp_time (an intended contact,
//              up to the collision level `upper`, as derive_detection_levels() takes it).
// The level's model term N dt |M^-1| (t_W + t_F + s m) is then |M^-1| (2 f_c P_step +
// U P_ramp + P_step m): t_W = upper P_ramp / (N dt), s = max_j P_step,j / (N dt).
// The terms are added at their worst on every joint at once (a bound, not a likelihood).
// The friction term is split off (t_F = 2 f_c P_step / (N dt), velocity_window_friction) and
// counts only for joints that stopped or were stuck within the window and its baseline
// (velocity_window_stops()); the stop speed is z sigma_qd of the stated qd noise (z of
// the false-alarm target over 21 signals: a stuck joint's measured speed stays below it)
// and at least kVelocityWindowStopFloor (a stuck joint's creep in the plant's solver).
inline constexpr double kVelocityWindowStopFloor = 1e-3;  // [rad/s]
struct VelocityWindowModel {
  Vec7 step_peak = Vec7::Zero();  // P_step [s]
  Vec7 ramp_peak = Vec7::Zero();  // P_ramp [s]
  Vec7 torque = Vec7::Zero();     // t_W = upper P_ramp / (N dt) [N m] (velocity_window_torque)
  Vec7 friction = Vec7::Zero();   // t_F [N m] (velocity_window_friction)
  double margin = 0.0;            // s (velocity_window_margin)
  double stop_speed = 0.0;        // [rad/s] (velocity_window_stop_speed)
};
// Zero (nothing to bound) with the window off or dt <= 0.
[[nodiscard]] VelocityWindowModel velocity_window_model(const CollisionConfig& cc,
                                                        const Vec7& main_gain, bool euler_observer,
                                                        const ModelUncertainty& model,
                                                        const SensorModel& sensors,
                                                        double dt) noexcept;

// The window's model term of a configuration from the stated uncertainty (the simulation's
// and the Linux board program's `derived_window_levels`): velocity_window_model() on cc
// (ModelUncertainty's defaults) written into cc.velocity_window_torque, _friction, _margin
// and _stop_speed; nothing with the window off (returns the zero model then).
VelocityWindowModel set_velocity_window_levels(CollisionConfig& cc, const Vec7& main_gain,
                                               bool euler_observer, const SensorModel& sensors,
                                               double dt) noexcept;

// max over a grid of the joint range of |M_j,:| (2-norm of row j of M) [kg m^2]: joints 2-6
// at 7 values each from q_min to q_max (M does not depend on q1; q7 moves only the tool's
// symmetric inertia). 16807 evaluations of M: a configure-time computation (tens of ms on
// a host), not one for a control cycle.
[[nodiscard]] Vec7 inertia_row_bound(const model::Params& mp) noexcept;

// The levels' noise terms of a configuration from its stated sensor model (issue 19 item 2;
// the simulation's and the Linux board program's `noise_levels`): derive_detection_levels()
// on cc (its gains and false-alarm target, ModelUncertainty's defaults) with the |M_j,:|
// bound `row_bound` (inertia_row_bound()) and, with sensors.estimator, the filter at the
// inertia of q_d (the gains configure() computes there). Writes cc.residual_noise,
// impact_noise and noise_sigmas, and with at_pose noise_row_bound = row_bound (the noise at
// the arm's pose each cycle; else 0: the bound). Exact sensors: zero noise terms. Setting
// them again gives the same values (the isolation rule adds its noise share itself).
DetectionLevels set_noise_levels(CollisionConfig& cc, const SensorModel& sensors,
                                 bool euler_observer, const model::Params& mp,
                                 const Vec7& row_bound, const Vec7& q_d, double dt,
                                 bool at_pose) noexcept;

// The isolation rule's level: isolation_level + isolation_noise_sigmas x residual_noise.
[[nodiscard]] inline Vec7 isolation_levels(const CollisionConfig& c) noexcept {
  return c.isolation_level + c.isolation_noise_sigmas * c.residual_noise;
}

// Isolation: the most distal joint j (1..7) with |e_j| > level_j + fraction x max|e|;
// 0 if none.
[[nodiscard]] inline std::uint8_t isolate_link(const Vec7& e, const Vec7& level,
                                               double fraction) noexcept {
  const double rel = fraction * e.cwiseAbs().maxCoeff();
  for (int j = 6; j >= 0; --j)
    if (std::abs(e(j)) > level(j) + rel) return static_cast<std::uint8_t>(j + 1);
  return 0;
}

// The best contact hypothesis on one link's surface: the contact point and the force in
// its friction cone with the smallest |J_p^T F - e| (all 7 joints). The point: at each
// station of a cylinder (the sphere's centre), the force through the axis, then the
// point where it enters the surface. Sign: a force F on the robot gives tau_ext =
// -J^T F and r -> -tau_ext = J^T F (docs/architecture.md). After
// model::update_kinematics (or update_dynamics) of `ws`. firmware/src/collision.cpp.
struct SurfaceFit {
  double residual = -1.0;                           // [N m]; < 0: not fitted
  Vec3 force = Vec3::Zero(), point = Vec3::Zero();  // base frame
};
[[nodiscard]] SurfaceFit fit_link_surface(const CollisionConfig& cc, const model::Workspace& ws,
                                          int link, const Vec7& e) noexcept;
// The same over the stations [first, last) of the link's surface only (a cylinder has
// kCylinderStations, a sphere 1), merged into `fit` (the better of it and these).
void fit_link_stations(const CollisionConfig& cc, const model::Workspace& ws, int link,
                       const Vec7& e, int first, int last, SurfaceFit& fit) noexcept;
[[nodiscard]] int surface_stations(const CollisionConfig& cc, int link) noexcept;

// min |A F - e|^2 over F in the polyhedral cone of kConeEdges edges around the unit
// inward normal n (friction coefficient mu, edges on the circular cone), given
// N = A^T A, b = A^T e and c = e^T e; returns the minimum (>= 0) and the force. Exact:
// the minimum is inside the cone (the unconstrained least squares), on one of its faces,
// on an edge or at the apex, and each is tried.
[[nodiscard]] double cone_least_squares(const Mat3& N, const Vec3& b, double c, const Vec3& n,
                                        double mu, Vec3& F) noexcept;

// Whether link `link`'s collision surface is coaxial with its own joint (a cylinder along
// the joint's axis, or a sphere centred on it): a radial force on it then leaves that
// joint without torque (links 3, 5 and the tool on the LWR).
[[nodiscard]] bool coaxial_with_its_joint(const CollisionConfig& cc, const model::Workspace& ws,
                                          int link) noexcept;

// The distance of point p (base frame) from link `link`'s collision surface
// (CollisionConfig::shapes, at ws's pose) [m]; 0 on it.
[[nodiscard]] double distance_to_surface(const CollisionConfig& cc, const model::Workspace& ws,
                                         int link, const Vec3& p) noexcept;

// What the tool's force sensor says during an event (Input::f_tip split by
// intentional_contact_force(), task_law.hpp): the accidental part of the sensed force on
// the robot, through the detection observer's first-order filter (K_det, so that it has
// r_det's dynamics) and less the same baseline as e (its low pass latched at an impact's
// onset) [N, base frame]. available false: no sensor (the tool is then a hypothesis like
// any other link).
struct ToolForce {
  bool available = false;
  Vec3 force = Vec3::Zero();
};

// |J_tool^T F - e| over the 7 joints, J_tool the point Jacobian at the tool's contact
// surface (shapes[6]'s centre): how far the sensed tool force explains e [N m].
[[nodiscard]] double tool_force_residual(const CollisionConfig& cc, const model::Workspace& ws,
                                         const Vec7& e, const Vec3& force) noexcept;

// Isolation by the fit, isolation_stations_per_cycle stations of one link per call (a
// call per cycle while an event lasts). The first call of a sweep latches e and starts at
// the rule's link L = isolate_link(e) (no contact proximal to the most distal joint with
// a clear torque); a sweep restarts when |e| grows past twice the latched one (a rising
// impact); after links L..7 it decides: among the links whose residual is within the tie band of
// the smallest, the most distal that is not degenerate (its joint sees the force, or its surface is
// coaxial with its joint); the next call starts over on the e of its cycle. Beyond the
// residual (CollisionConfig::isolation_tool_sensor, isolation_prefer_seen_joint): the
// tool's force sensor decides the tool (`tool`, latched with e), a coaxial link whose
// joint sees nothing gives way to a proximal link in the band whose joint does, stated as
// ambiguous_link, and a point at the junction with a neighbour states that neighbour.
struct IsolationSweep {
  Vec7 e = Vec7::Zero();  // latched at the sweep's start
  ToolForce tool{};       // latched with e
  int next = 0;           // the link the next call fits; 0 starts a sweep
  int station = 0;        // its next station
  int age = 0;            // calls since this sweep latched e
  int first = 0;          // the rule's link, the sweep's first candidate
  std::array<SurfaceFit, 7> fits{};
  // The last completed sweep.
  bool done = false;
  std::uint8_t link = 0, ambiguous_link = 0;
  SurfaceFit best{};
  int result_age = 0;  // calls since the e it explains was latched
};
void isolation_sweep_step(const CollisionConfig& cc, const model::Workspace& ws,
                          IsolationSweep& sweep, const Vec7& e,
                          const ToolForce& tool = ToolForce{}) noexcept;

}  // namespace lwrctl::firmware
