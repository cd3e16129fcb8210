#pragma once
// Collision handling on the generalized-momentum residual (issue 12; Haddadin, De Luca,
// Albu-Schaeffer, "Robot collisions: a survey on detection, isolation, and
// identification", IEEE T-RO 33(6), 2017; De Luca et al., IROS 2006).
//
// The controller already runs the paper's observer (eq. 21, K = 50 1/s) for the
// compensation of eq. 23-25. Detection uses a second residual with its own, faster gain
// on the same momentum balance (so the compensation keeps the paper's observer):
//
//   detection: per joint, |r_det,j| against two thresholds that grow with the joint
//     speed (model error grows with it): contact above lower_j + speed_margin_j |qd_j|,
//     collision above upper_j + speed_margin_j |qd_j|, or above the contact level with
//     a fast rise (|dr_det,j/dt| > impact_rate_j: an impact, not a push). Hysteresis:
//     the contact class ends when every joint is below release_fraction x its level.
//   isolation: tau_ext = J_c^T F reaches only the joints up to the contact link, so the
//     contact link is the most distal joint whose |r_det| exceeds isolation_fraction x
//     its contact level. Ambiguous case, stated: a force whose line passes through the
//     axes of the distal joints leaves them without torque, and the link found is then
//     proximal to the true one.
//   identification (on the detection cycle and while the class lasts): candidate points
//     on the contact link's axis (from its frame origin to twice its centre of mass, the
//     model's link geometry), for each the force F minimising |J_p^T F - (-r_det)| over
//     joints 1..link, and the best point with its fit residual.
//   reaction (CollisionConfig::reaction), for the collision class only, latched until
//     clear_collision(): continue (the paper's behaviour), reflex (gravity + K_R r_det +
//     damping: the arm gives way in the direction it was struck, for reflex_time, then
//     holds as a joint impedance), stop (gravity + bounded deceleration to rest, then
//     hold).
#include <array>
#include <cmath>
#include <cstdint>

#include "lwrctl/firmware/task_stack.hpp"

namespace lwrctl::firmware {

enum class ContactClass : std::uint8_t {
  kNone,
  kContact,    // between the lower and the upper level: reported, the tasks go on
  kCollision,  // above the upper level (or an impact): the reaction acts
};

enum class CollisionReaction : std::uint8_t {
  kContinue,  // report only: tasks held, null space compliant (the paper)
  kReflex,    // gravity + K_R r_det - D qd for reflex_time, then joint-impedance hold
  kStop,      // gravity + deceleration bounded by stop_deceleration, then hold
};

struct CollisionConfig {
  // Off by default: the levels below are libfranka-like starting points, not yet set by
  // the randomized impact study of issue 12 (with a plant 0.6x the model, the gravity
  // error alone exceeds them). Enable per application.
  bool enabled = false;
  // Levels per joint [N m] (franka_ros2's defaults are 14-25 lower, 24-35 upper; the
  // LWR's wrist joints are weaker, the levels scale with the torque limits).
  Vec7 lower = (Vec7() << 14, 14, 12, 12, 8, 5, 5).finished();
  Vec7 upper = (Vec7() << 28, 28, 22, 22, 15, 9, 9).finished();
  // Added to both levels per rad/s of joint speed [N m s/rad]: the model's error grows
  // with the speed (friction, Coriolis terms).
  Vec7 speed_margin = Vec7::Constant(2.0);
  // A rise of |r_det,j| faster than this, above the contact level, is an impact [N m/s].
  Vec7 impact_rate = Vec7::Constant(500.0);
  double release_fraction = 0.5;    // hysteresis of the contact class, in (0, 1)
  double isolation_fraction = 0.5;  // joint "significant" above this x its contact level
  double detection_gain = 500.0;    // K of the detection residual [1/s] (K dt <= 2)
  CollisionReaction reaction = CollisionReaction::kReflex;
  Vec7 reflex_gain = Vec7::Constant(1.0);  // K_R
  double reflex_time = 0.2;                // [s], then hold
  double stop_deceleration = 5.0;          // [rad/s^2] per joint
  Vec7 hold_stiffness = Vec7::Constant(50.0);  // joint impedance after reflex / stop
  Vec7 hold_damping = (Vec7() << 5, 5, 3, 3, 1, 1, 0.2).finished();
  // Contact-point hypotheses of identification: a segment per link in its DH frame,
  // sampled at kIdentificationPoints points. Defaults from model/lwr4.json's link
  // geometry: from the frame origin to twice the centre of mass; link 7 with the tool
  // up to the tool tip.
  std::array<Vec3, 7> segment_begin{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
                                    Vec3::Zero(), Vec3::Zero(), Vec3(0, 0, -0.028)};
  std::array<Vec3, 7> segment_end{Vec3(0, -0.2005, 0), Vec3(0, 0, 0.2), Vec3(0, 0.2, 0),
                                  Vec3(0, 0, 0.2),     Vec3(0, -0.19, 0), Vec3::Zero(),
                                  Vec3(0, 0, 0.045)};
};

inline constexpr int kIdentificationPoints = 9;

// What the pipeline reports every cycle (Output::collision).
struct CollisionReport {
  ContactClass contact_class = ContactClass::kNone;
  bool impact = false;      // a fast rise caused or accompanies the class
  bool reacting = false;    // the latched reaction is acting (collision class seen)
  std::uint8_t link = 0;    // isolated contact link 1..7, 0 = none
  Vec3 force = Vec3::Zero();  // identified contact force on the robot, base frame [N]
  Vec3 point = Vec3::Zero();  // identified contact point, base frame [m]
  double fit_residual = 0.0;  // |J_p^T F + r_det| over joints 1..link [N m]
  double time_since_detection = 0.0;  // [s] since the class left kNone (0 without)
  Vec7 residual = Vec7::Zero();  // r_det (-> -tau_ext, like Output::residual)
  Vec7 level = Vec7::Zero();     // this cycle's contact level per joint [N m]
};

// Classification of one cycle (pure): class, impact, the joint levels. `rate` is
// d|r_det|/dt estimated by the caller; `previous` the class of the last cycle.
struct Classification {
  ContactClass contact_class = ContactClass::kNone;
  bool impact = false;
  Vec7 lower_level = Vec7::Zero();
  Vec7 upper_level = Vec7::Zero();
};

[[nodiscard]] inline Classification classify(const CollisionConfig& c, const Vec7& r_det,
                                             const Vec7& rate, const Vec7& qd,
                                             ContactClass previous) noexcept {
  Classification out;
  out.lower_level = c.lower + c.speed_margin.cwiseProduct(qd.cwiseAbs());
  out.upper_level = c.upper + c.speed_margin.cwiseProduct(qd.cwiseAbs());
  const Vec7 a = r_det.cwiseAbs();
  bool contact = false, collision = false, impact = false, holding = false;
  for (int j = 0; j < 7; ++j) {
    const bool over_lower = a(j) > out.lower_level(j);
    contact = contact || over_lower;
    const bool fast = rate(j) > c.impact_rate(j);
    impact = impact || (over_lower && fast);
    collision = collision || a(j) > out.upper_level(j) || (over_lower && fast);
    holding = holding || a(j) > c.release_fraction * out.lower_level(j);
  }
  out.impact = impact;
  if (collision) {
    out.contact_class = ContactClass::kCollision;
  } else if (contact || (previous != ContactClass::kNone && holding)) {
    // Hysteresis: a class that was set stays at least a contact until every joint is
    // below release_fraction x its level.
    out.contact_class = ContactClass::kContact;
  }
  return out;
}

// Isolation: the most distal joint with |r_det,j| > fraction x level_j (1..7), 0 if none.
[[nodiscard]] inline std::uint8_t isolate_link(const Vec7& r_det, const Vec7& level,
                                               double fraction) noexcept {
  for (int j = 6; j >= 0; --j)
    if (std::abs(r_det(j)) > fraction * level(j)) return static_cast<std::uint8_t>(j + 1);
  return 0;
}

}  // namespace lwrctl::firmware
