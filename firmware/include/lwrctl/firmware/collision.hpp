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
//   detection: per joint, with the margin m_j = speed_margin_j |qd_j| +
//     acceleration_margin_j max|qdd_cmd| (the model's error grows with the speed and the
//     acceleration), contact when |r_det,j| > lower_j + m_j; collision
//     when |r_det,j| > upper_j + m_j (the two thresholds of libfranka's
//     setCollisionBehavior) or when |r_hp,j| > impact_j + m_j (an impact, also below
//     the upper level). Hysteresis: a class that was set stays at least a contact
//     until every joint is below release_fraction x both its contact and impact levels.
//   isolation (the survey, sec. V): tau_ext = -J_c^T F reaches only joints 1..L of the
//     contact link L, so L is the most distal joint whose collision torque e_j exceeds
//     isolation_level_j + isolation_fraction x max_k |e_k|. e = r_hp at the onset of an
//     impact (free of the static model error), r_det for a contact. Ambiguous case,
//     stated: a force whose line passes through (or is parallel to) the axes of the
//     distal joints leaves them without torque, and the link found is then proximal to
//     the true one.
//   identification (the survey, sec. VI): on the event's collision torque e (r_det minus
//     the low pass of r_det latched at the onset of an impact, r_det for a contact) the
//     force F minimising |J_p^T F - e| over joints 1..L for each of kIdentificationPoints
//     candidate points p on the isolated link's segment (its axis through the model's
//     geometry), the best point with its fit residual.
//   reaction (CollisionConfig::reaction), for the collision class only, latched until
//     Controller::clear_collision(): continue (the paper's behaviour: tasks held, null
//     space compliant), reflex (gravity + K_R e - D qd: the "reflex torque" of De Luca
//     2006, the arm gives way in the direction it was struck, for reflex_time, then a
//     joint impedance where it is), stop (gravity + bounded deceleration to rest, then
//     the same hold).
#include <array>
#include <cmath>
#include <cstdint>

#include <Eigen/Cholesky>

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

struct CollisionConfig {
  // Off by default (step() then does no collision work at all). The levels below are
  // the ones of the randomized impact study of docs/collisions.md on the Bullet plant
  // (nominal model, +-10 % masses, friction, the paper's pushes, fast free motion).
  bool enabled = false;
  // Levels on |r_det| per joint [N m]: contact (lower) and collision (upper). Above the
  // paper's pushes (up to ~12 N m) and the gravity error of a +-10 % mass mismatch.
  Vec7 lower = (Vec7() << 3, 3, 2, 2, 1, 0.5, 0.5).finished();
  Vec7 upper = (Vec7() << 25, 25, 15, 15, 8, 4, 4).finished();
  // Level on |r_hp| per joint [N m]: an impact.
  Vec7 impact = (Vec7() << 0.8, 0.8, 0.5, 0.5, 0.25, 0.15, 0.15).finished();
  // Added to every level per rad/s of joint speed [N m s/rad].
  Vec7 speed_margin = (Vec7() << 1.0, 1.0, 0.5, 0.5, 0.2, 0.1, 0.1).finished();
  // Added to every level per rad/s^2 of the largest commanded joint acceleration
  // M^-1 (tau - C qd - g) of the last cycle [N m s^2/rad]: the inertia error of the model
  // (about 10 % of M's diagonal). Commanded, so an impact's own acceleration does not
  // raise the levels.
  Vec7 acceleration_margin = (Vec7() << 0.06, 0.06, 0.02, 0.02, 0.005, 0.0025, 0.0025).finished();
  // No class for this long after start() [s]: the static model error appears as a step
  // in r_det at the start and would look like an impact.
  double startup_blanking = 0.05;
  double release_fraction = 0.5;  // hysteresis of the classes, in (0, 1)
  // Isolation: joint j is significant when |e_j| > isolation_level_j +
  // isolation_fraction x max_k |e_k| (the relative part covers the inertia error of a
  // mass mismatch, which grows with the impact).
  Vec7 isolation_level = (Vec7() << 0.3, 0.3, 0.2, 0.2, 0.1, 0.05, 0.05).finished();
  double isolation_fraction = 0.02;
  double detection_gain = 500.0;  // K_det [1/s]
  double impact_corner = 150.0;   // w_c of r_hp [1/s], below K_det
  CollisionReaction reaction = CollisionReaction::kReflex;
  Vec7 reflex_gain = Vec7::Constant(1.0);  // K_R
  double reflex_time = 0.2;                // [s], then hold
  double stop_deceleration = 5.0;          // [rad/s^2] per joint
  Vec7 hold_stiffness = Vec7::Constant(50.0);  // joint impedance after reflex / stop
  // Also the reflex's D; about twice the fallback's, so that the hold settles within ~1 s
  // from the speed the reflex leaves.
  Vec7 hold_damping = (Vec7() << 12, 12, 6, 6, 2, 1.5, 0.4).finished();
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

// What the pipeline reports every cycle (Output::collision); all zero when disabled.
struct CollisionReport {
  ContactClass contact_class = ContactClass::kNone;
  bool impact = false;      // the impact level is exceeded this cycle
  bool reacting = false;    // the latched reaction is acting (collision class seen)
  std::uint8_t link = 0;    // isolated contact link 1..7, 0 = none
  Vec3 force = Vec3::Zero();  // identified contact force on the robot, base frame [N]
  Vec3 point = Vec3::Zero();  // identified contact point, base frame [m]
  double fit_residual = 0.0;  // |J_p^T F - e| over joints 1..link [N m]
  double time_since_detection = 0.0;  // [s] since the class left kNone (0 without)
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

// `qdd_cmd`: the largest commanded joint acceleration [rad/s^2] (0 in pure tests).
[[nodiscard]] inline Classification classify(const CollisionConfig& c, const Vec7& r_det,
                                             const Vec7& r_hp, const Vec7& qd,
                                             ContactClass previous,
                                             double qdd_cmd = 0.0) noexcept {
  Classification out;
  const Vec7 m = c.speed_margin.cwiseProduct(qd.cwiseAbs()) + c.acceleration_margin * qdd_cmd;
  out.lower_level = c.lower + m;
  out.upper_level = c.upper + m;
  out.impact_level = c.impact + m;
  bool contact = false, collision = false, impact = false, holding = false;
  for (int j = 0; j < 7; ++j) {
    const double a = std::abs(r_det(j)), h = std::abs(r_hp(j));
    contact = contact || a > out.lower_level(j);
    impact = impact || h > out.impact_level(j);
    collision = collision || a > out.upper_level(j);
    holding = holding || a > c.release_fraction * out.lower_level(j) ||
              h > c.release_fraction * out.impact_level(j);
  }
  out.impact = impact;
  if (collision || impact) {
    out.contact_class = ContactClass::kCollision;
  } else if (contact || (previous != ContactClass::kNone && holding)) {
    out.contact_class = ContactClass::kContact;
  }
  return out;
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

// Identification: the point of link `link`'s segment (1..7) and the force F on the robot
// (base frame) that best explain e = J_p^T F over joints 1..link, least squares. Sign:
// a force F on the robot gives tau_ext = -J^T F and r -> -tau_ext = J^T F
// (docs/architecture.md). With link < 3 the normal equations are rank deficient and a
// small regularisation picks the least-norm force. After model::update_kinematics (or
// update_dynamics) of `ws`.
inline void identify_contact(const CollisionConfig& cc, const model::Workspace& ws, int link,
                             const Vec7& e, CollisionReport& rep) noexcept {
  if (link < 1 || link > 7) return;
  const auto i = static_cast<std::size_t>(link - 1);
  Vec7 target = e;
  for (int j = link; j < 7; ++j) target(j) = 0.0;
  double best = -1.0;
  for (int k = 0; k < kIdentificationPoints; ++k) {
    const double t = static_cast<double>(k) / static_cast<double>(kIdentificationPoints - 1);
    const Vec3 s = cc.segment_begin[i] + t * (cc.segment_end[i] - cc.segment_begin[i]);
    Mat67 J;
    model::point_jacobian(ws, static_cast<model::Frame>(link - 1), s, J);
    Eigen::Matrix<double, 7, 3> A = J.topRows<3>().transpose();
    for (int j = link; j < 7; ++j) A.row(j).setZero();
    const Mat3 N = A.transpose() * A + 1e-9 * Mat3::Identity();
    const Vec3 F = N.llt().solve(A.transpose() * target);
    const double res = (A * F - target).norm();
    if (best < 0.0 || res < best) {
      best = res;
      rep.force = F;
      const model::Pose& P = ws.frame[i];
      rep.point = P.R * s + P.p;
    }
  }
  rep.fit_residual = best;
}

}  // namespace lwrctl::firmware
