// Isolation and identification by a contact fit over the links' surfaces (collision.hpp).
// Compiled once here, not in each case's translation unit: the fit is the same for every
// task stack.
#include "lwrctl/firmware/collision.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "lwrctl/firmware/observer.hpp"

namespace lwrctl::firmware {
namespace {

// cos and sin of k x 45 degrees: the directions of the cone's edges.
constexpr double kHalfSqrt2 = 0.70710678118654752440;
constexpr double kCos8[kConeEdges] = {1,  kHalfSqrt2,  0, -kHalfSqrt2,
                                      -1, -kHalfSqrt2, 0, kHalfSqrt2};
constexpr double kSin8[kConeEdges] = {0, kHalfSqrt2,  1,  kHalfSqrt2,
                                      0, -kHalfSqrt2, -1, -kHalfSqrt2};

// Solution of the symmetric 3 x 3 system N x = b by the adjugate, N regularised by a
// trace-relative 1e-9 so that a rank-deficient N (hypotheses on links 1 and 2, which
// only joints 1-2 see) gives the least-norm solution and no division by zero.
Vec3 solve_sym3(const Mat3& N, const Vec3& b) noexcept {
  const double eps = 1e-9 * (N.trace() + 1e-12);
  Mat3 A = N;
  A.diagonal().array() += eps;
  Mat3 adj;
  adj(0, 0) = A(1, 1) * A(2, 2) - A(1, 2) * A(2, 1);
  adj(0, 1) = A(0, 2) * A(2, 1) - A(0, 1) * A(2, 2);
  adj(0, 2) = A(0, 1) * A(1, 2) - A(0, 2) * A(1, 1);
  adj(1, 0) = adj(0, 1);
  adj(1, 1) = A(0, 0) * A(2, 2) - A(0, 2) * A(2, 0);
  adj(1, 2) = A(0, 2) * A(1, 0) - A(0, 0) * A(1, 2);
  adj(2, 0) = adj(0, 2);
  adj(2, 1) = adj(1, 2);
  adj(2, 2) = A(0, 0) * A(1, 1) - A(0, 1) * A(1, 0);
  const double det = A(0, 0) * adj(0, 0) + A(0, 1) * adj(1, 0) + A(0, 2) * adj(2, 0);
  if (!(std::abs(det) > 0.0)) return Vec3::Zero();
  return (adj * b) / det;
}

// The sums of squares of one noise sample's response through r_det and r_hp (the
// recurrences of observer.hpp and update_collision), the sample entering qd^ through the
// estimator's error recursion (gain column `k_col` of `k`) or directly (k null). Both
// detection poles are inside the unit circle (|a| < 1 for K dt < 2, checked by
// configure(); 0 < alpha < 1), and so are the steady filter's ((I - K) F): the sums are
// taken until every state has fallen below 1e-13 of its peak, or for `terms` samples.
struct NoiseGains {
  double residual2 = 0.0, impact2 = 0.0;
};
NoiseGains noise_response(double a, double g, double alpha, const JointEstimatorGains* k, int k_col,
                          double dt, int terms) noexcept {
  NoiseGains out;
  double r = 0.0, low = 0.0, p_prev = 0.0;
  double e0 = 0.0, e1 = 0.0;  // the filter's error (q, qd)
  double peak_e0 = 0.0, peak_e1 = 0.0, peak_r = 0.0;
  for (int i = 0; i < terms; ++i) {
    double p;
    if (k == nullptr) {
      p = i == 0 ? 1.0 : 0.0;
    } else {
      // Prior e- = F e+, then e+ = (I - K) e- + K n with n the unit sample at i = 0.
      const double m0 = e0 + dt * e1, m1 = e1;
      const double n0 = i == 0 && k_col == 0 ? 1.0 : 0.0, n1 = i == 0 && k_col == 1 ? 1.0 : 0.0;
      e0 = m0 + k->both[0][0] * (n0 - m0) + k->both[0][1] * (n1 - m1);
      e1 = m1 + k->both[1][0] * (n0 - m0) + k->both[1][1] * (n1 - m1);
      p = e1;
    }
    r = a * r + g * (p - p_prev);
    p_prev = p;
    low += alpha * (r - low);
    const double hp = r - low;
    out.residual2 += r * r;
    out.impact2 += hp * hp;
    peak_e0 = std::max(peak_e0, std::abs(e0));
    peak_e1 = std::max(peak_e1, std::abs(e1));
    peak_r = std::max(peak_r, std::abs(r));
    constexpr double kSettled = 1e-13;
    if (i > 0 && std::abs(e0) <= kSettled * peak_e0 && std::abs(e1) <= kSettled * peak_e1 &&
        std::abs(r) <= kSettled * peak_r && std::abs(low) <= kSettled * peak_r)
      break;
  }
  return out;
}

}  // namespace

double cone_least_squares(const Mat3& N, const Vec3& b, double c, const Vec3& n, double mu,
                          Vec3& F) noexcept {
  const auto value = [&](const Vec3& f) { return c - 2.0 * b.dot(f) + f.dot(N * f); };
  const Vec3 t1 = n.unitOrthogonal(), t2 = n.cross(t1);
  Vec3 d[kConeEdges];
  for (int k = 0; k < kConeEdges; ++k) d[k] = n + mu * (kCos8[k] * t1 + kSin8[k] * t2);
  // Inside: the unconstrained least squares is the answer when it lies in the cone (on
  // the inner side of every face plane d_k x d_k+1).
  const Vec3 F0 = solve_sym3(N, b);
  bool inside = true;
  for (int k = 0; k < kConeEdges && inside; ++k)
    inside = F0.dot(d[k].cross(d[(k + 1) % kConeEdges])) >= 0.0;
  if (inside) {
    F = F0;
    return std::max(0.0, value(F0));
  }
  // Otherwise on the boundary: the apex, an edge or a face (two adjacent edges with
  // non-negative weights), each the exact minimum of its piece.
  Vec3 Nd[kConeEdges];
  for (int k = 0; k < kConeEdges; ++k) Nd[k] = N * d[k];
  double best = c;
  F = Vec3::Zero();
  for (int k = 0; k < kConeEdges; ++k) {
    const int l = (k + 1) % kConeEdges;
    const double gk = d[k].dot(b), gl = d[l].dot(b);
    const double Gkk = d[k].dot(Nd[k]), Gll = d[l].dot(Nd[l]), Gkl = d[k].dot(Nd[l]);
    if (gk > 0.0 && Gkk > 0.0) {
      const double lam = gk / Gkk, v = c - gk * lam;
      if (v < best) {
        best = v;
        F = lam * d[k];
      }
    }
    const double det = Gkk * Gll - Gkl * Gkl;
    if (det > 1e-12 * Gkk * Gll) {
      const double inv = 1.0 / det;
      const double lk = (Gll * gk - Gkl * gl) * inv, ll = (Gkk * gl - Gkl * gk) * inv;
      if (lk >= 0.0 && ll >= 0.0) {
        const double v = c - (lk * gk + ll * gl);
        if (v < best) {
          best = v;
          F = lk * d[k] + ll * d[l];
        }
      }
    }
  }
  return std::max(0.0, best);
}

int surface_stations(const CollisionConfig& cc, int link) noexcept {
  if (link < 1 || link > 7) return 0;
  return cc.shapes[static_cast<std::size_t>(link - 1)].half_length > 0.0 ? kCylinderStations : 1;
}

SurfaceFit fit_link_surface(const CollisionConfig& cc, const model::Workspace& ws, int link,
                            const Vec7& e) noexcept {
  SurfaceFit out;
  fit_link_stations(cc, ws, link, e, 0, surface_stations(cc, link), out);
  return out;
}

void fit_link_stations(const CollisionConfig& cc, const model::Workspace& ws, int link,
                       const Vec7& e, int first, int last, SurfaceFit& out) noexcept {
  if (link < 1 || link > 7) return;
  const auto i = static_cast<std::size_t>(link - 1);
  const auto frame = static_cast<model::Frame>(link - 1);
  const ContactShape& sh = cc.shapes[i];
  const model::Pose& P = ws.frame[i];
  const double c = e.squaredNorm();
  const bool cylinder = sh.half_length > 0.0;
  const Vec3 a = P.R * sh.axis;  // base frame
  last = std::min(last, surface_stations(cc, link));
  // The contact normals around the force's direction across the axis: every half step of
  // the search (kContactAngles steps over +-atan(mu)), so the refinement reuses them.
  constexpr int kHalfSteps = 2 * kContactAngles + 1;
  const double span = std::atan(cc.friction_coefficient);
  const double half = span / (kContactAngles - 1);
  std::array<double, kHalfSteps> cos_t{}, sin_t{};
  for (int k = 0; k < kHalfSteps; ++k) {
    const double ang = -span - half + half * k;
    cos_t[static_cast<std::size_t>(k)] = std::cos(ang);
    sin_t[static_cast<std::size_t>(k)] = std::sin(ang);
  }
  double best = out.residual >= 0.0 ? out.residual * out.residual : -1.0;
  for (int st = std::max(first, 0); st < last; ++st) {
    const double z =
        cylinder ? sh.half_length * (static_cast<double>(2 * st + 1) / kCylinderStations - 1.0)
                 : 0.0;
    const Vec3 q = sh.center + z * sh.axis;  // on the axis (the centre), DH frame
    // The Jacobian at q once: a point p = q + d of the same link has
    // J_p = A - [d]x B (A, B the linear and angular rows at q), so that N = J_p J_p^T and
    // b = J_p e follow from A A^T, A B^T, B B^T, A e and B e with 3 x 3 algebra.
    Mat67 J;
    model::point_jacobian(ws, frame, q, J);
    const Eigen::Matrix<double, 3, 7> A = J.topRows<3>(), B = J.bottomRows<3>();
    const Mat3 AA = A * A.transpose(), AB = A * B.transpose(), BB = B * B.transpose();
    const Vec3 Ae = A * e, Be = B * e;
    // Start: the force through q, unconstrained (the line of a radial force passes
    // through the axis, so this is exact for it at any angle around the axis).
    Vec3 F = solve_sym3(AA, Ae);
    // Then the contact point where that force enters the surface and the cone fit there.
    // A sphere: from the force's direction, twice. A cylinder: the normal is the
    // force's part across the axis turned by up to the cone's angle (friction tilts the
    // force away from the normal), searched at kContactAngles angles, then once more
    // halfway to the best one's neighbours.
    Vec3 d_best = Vec3::Zero(), F_best = F;
    double v = c;
    const auto fit_at = [&](const Vec3& n_in, Vec3& f) {
      const Vec3 d = -sh.radius * n_in;  // q to the contact point, base frame
      Mat3 S;
      S << 0, -d.z(), d.y(), d.z(), 0, -d.x(), -d.y(), d.x(), 0;
      const Mat3 SAB = S * AB.transpose();
      const Mat3 N = AA - SAB - SAB.transpose() + S * BB * S.transpose();
      const double val =
          cone_least_squares(N, Vec3(Ae - S * Be), c, n_in, cc.friction_coefficient, f);
      if (val < v) {
        v = val;
        F_best = f;
        d_best = d;
      }
    };
    if (!cylinder) {
      Vec3 n_in = -Vec3::UnitZ();
      for (int it = 0; it < 2; ++it) {
        if (F.norm() > 1e-12) n_in = F.normalized();
        v = c;
        fit_at(n_in, F);
        F = F_best;
      }
    } else {
      const Vec3 across = F - F.dot(a) * a;
      const Vec3 u0 = across.norm() > 1e-9 * (1.0 + F.norm()) ? Vec3(across.normalized())
                                                              : Vec3(a.unitOrthogonal());
      const Vec3 w0 = a.cross(u0);
      const auto normal = [&](int k) {
        const auto kk = static_cast<std::size_t>(k);
        return Vec3(cos_t[kk] * u0 + sin_t[kk] * w0);
      };
      int best_k = 1;
      for (int k = 1; k < kHalfSteps; k += 2) {
        const double before = v;
        Vec3 f;
        fit_at(normal(k), f);
        if (v < before) best_k = k;
      }
      for (const int k : {best_k - 1, best_k + 1}) {
        Vec3 f;
        fit_at(normal(k), f);
      }
    }
    F = F_best;
    if (best < 0.0 || v < best) {
      best = v;
      out.force = F;
      out.point = P.R * q + P.p + d_best;
    }
  }
  if (best >= 0.0) out.residual = std::sqrt(std::max(0.0, best));
}

bool coaxial_with_its_joint(const CollisionConfig& cc, const model::Workspace& ws,
                            int link) noexcept {
  if (link < 1 || link > 7) return false;
  const auto i = static_cast<std::size_t>(link - 1);
  const ContactShape& sh = cc.shapes[i];
  Mat67 J;
  model::point_jacobian(ws, static_cast<model::Frame>(link - 1), sh.center, J);
  const auto c = static_cast<Eigen::Index>(link - 1);
  const Vec3 lever = J.block<3, 1>(0, c), joint_axis = J.block<3, 1>(3, c);
  // The centre on the joint's axis (no velocity from the joint), and a cylinder along it.
  const bool on_axis = lever.norm() < 1e-3 * sh.radius;
  if (sh.half_length <= 0.0) return on_axis;
  return on_axis && (ws.frame[i].R * sh.axis).cross(joint_axis).norm() < 1e-6;
}

double distance_to_surface(const CollisionConfig& cc, const model::Workspace& ws, int link,
                           const Vec3& p) noexcept {
  if (link < 1 || link > 7) return 0.0;
  const auto i = static_cast<std::size_t>(link - 1);
  const ContactShape& sh = cc.shapes[i];
  const Vec3 local = ws.frame[i].R.transpose() * (p - ws.frame[i].p) - sh.center;
  if (sh.half_length <= 0.0) return std::abs(local.norm() - sh.radius);
  const double t = local.dot(sh.axis);
  const double rho = (local - t * sh.axis).norm();
  const double beyond = std::abs(t) - sh.half_length;
  if (beyond <= 0.0) return std::abs(rho - sh.radius);  // beside the mantle (or inside)
  // Beyond an end: to the rim, or to the end disc when inside its radius.
  return std::hypot(beyond, std::max(0.0, rho - sh.radius));
}

double tool_force_residual(const CollisionConfig& cc, const model::Workspace& ws, const Vec7& e,
                           const Vec3& force) noexcept {
  Mat67 J;
  model::point_jacobian(ws, model::Frame::kLink7, cc.shapes[6].center, J);
  return (J.topRows<3>().transpose() * force - e).norm();
}

void isolation_sweep_step(const CollisionConfig& cc, const model::Workspace& ws, IsolationSweep& sw,
                          const Vec7& e, const ToolForce& tool) noexcept {
  // A new sweep when none runs, or when the event's torque has grown past twice the
  // latched one (an impact still rising: the sweep would decide on its first
  // milliseconds).
  ++sw.result_age;
  if (sw.next == 0 || e.norm() > 2.0 * sw.e.norm()) {
    sw.next = 0;
    sw.age = 0;
    sw.e = e;
    sw.tool = tool;
    sw.first = isolate_link(e, isolation_levels(cc), cc.isolation_fraction);
    if (sw.first == 0) return;  // nothing significant in e yet
    sw.next = sw.first;
    sw.station = 0;
    for (SurfaceFit& f : sw.fits) f = SurfaceFit{};
  } else {
    ++sw.age;
  }
  if (sw.next < 1 || sw.next > 7) {
    sw.next = 0;
    return;
  }
  const int stations = surface_stations(cc, sw.next);
  const int last = std::min(stations, sw.station + std::max(1, cc.isolation_stations_per_cycle));
  fit_link_stations(cc, ws, sw.next, sw.e, sw.station, last,
                    sw.fits[static_cast<std::size_t>(sw.next - 1)]);
  sw.station = last;
  if (sw.station < stations) return;
  sw.station = 0;
  if (++sw.next <= 7) return;
  sw.next = 0;
  const double tol = cc.isolation_tie_fraction * sw.e.norm() + cc.isolation_tie_level;
  const auto residual = [&](int l) { return sw.fits[static_cast<std::size_t>(l - 1)].residual; };
  const auto sees = [&](int l) { return std::abs(sw.e(l - 1)) > tol; };
  // The tool's force sensor (issue 19): it sees every contact on the tool and none
  // elsewhere. The tool is the answer when the sensed accidental force explains e (then
  // nothing proximal is: a contact on links 1-6 leaves the sensor without force), and no
  // hypothesis when it does not (the sensor did not see the force the tool's fit needs).
  // "Explains": the sensed force is not much smaller than the tool's own best fit's,
  // |F_s| >= (1 - f) |F_fit|, and its torque points along e, cos(J^T F_s, e) >= 1 - f
  // (f = tool_sensor_fraction). Not |J^T F_s - e| itself: e carries its noise and the
  // model's error during a violent impact (with the sensing study's one cycle of delay,
  // tens of N m), the sensor neither.
  const bool sensor = cc.isolation_tool_sensor && sw.tool.available;
  const SurfaceFit& tool_fit = sw.fits[6];
  bool tool_seen = false;
  if (sensor && tool_fit.residual >= 0.0) {
    Mat67 J;
    model::point_jacobian(ws, model::Frame::kLink7, cc.shapes[6].center, J);
    const Vec7 tau_s = J.topRows<3>().transpose() * sw.tool.force;
    const double f = cc.tool_sensor_fraction;
    tool_seen = sw.tool.force.norm() >= (1.0 - f) * tool_fit.force.norm() &&
                tau_s.dot(sw.e) >= (1.0 - f) * tau_s.norm() * sw.e.norm();
  }
  if (tool_seen) {
    sw.done = true;
    sw.result_age = sw.age;
    sw.link = 7;
    sw.ambiguous_link = 0;
    sw.best = sw.fits[6];
    return;
  }
  const int last_link = sensor ? 6 : 7;
  // The smallest residual, and the band of the hypotheses that fit as well.
  int arg = 0;
  for (int l = sw.first; l <= last_link; ++l) {
    const double r = residual(l);
    if (r >= 0.0 && (arg == 0 || r < residual(arg))) arg = l;
  }
  if (arg == 0) return;
  // No candidate explains e (the rule's link too distal: its joint's torque from the
  // first milliseconds of an impact, before e had grown): no decision; the next call
  // starts over on the e of its cycle.
  if (residual(arg) > cc.isolation_poor_fit * sw.e.norm()) return;
  const double band = residual(arg) + tol;
  const auto in_band = [&](int l) { return residual(l) >= 0.0 && residual(l) <= band; };
  // In the band, the most distal link whose hypothesis is not degenerate: every joint
  // between the rule's link and it sees the force (|e_j| above the tolerance), and so
  // does its own joint unless its surface is coaxial with that joint (then a radial
  // force leaves the joint without torque by construction). A distal link that fits
  // only with its force's line through the axes of joints that see nothing is not
  // preferred.
  int proximal = arg;
  for (int l = sw.first; l <= last_link; ++l)
    if (in_band(l)) proximal = std::min(proximal, l);
  int pick = proximal;
  int seen_pick = 0;  // the most distal such link whose own joint sees the force
  bool chain = true;  // joints first+1 .. l-1 all see the force
  for (int l = sw.first; l <= last_link; ++l) {
    if (in_band(l) && l >= pick && chain && (sees(l) || coaxial_with_its_joint(cc, ws, l))) {
      pick = l;
      if (sees(l)) seen_pick = l;
    }
    if (l > sw.first) chain = chain && sees(l);
  }
  int link = pick, ambiguous = proximal != pick ? proximal : 0;
  // A coaxial link whose joint sees nothing fits only with a force without a component
  // around its axis (friction gives one unless the slip is exactly axial); a proximal
  // link in the band whose own joint sees the force needs no such coincidence. That one
  // is the answer, the coaxial one the stated alternative (the upper-arm tube: a contact
  // on link 3 shows on joint 3, one on link 2 cannot). Only where fewer than three joints
  // see the force: its line is then not fixed and every point of the tube fits; with
  // three or more the line is, and the residual tells the links apart (the forearm's
  // links 4 and 5 around joint 5's axis: the coaxial link's fit is the better guide,
  // tuning seed 1).
  int seeing = 0;
  for (int j = 1; j <= 7; ++j) seeing += sees(j) ? 1 : 0;
  if (cc.isolation_prefer_seen_joint && seeing < 3 && !sees(pick) && seen_pick > 0 &&
      seen_pick < pick) {
    link = seen_pick;
    ambiguous = pick;
  }
  // A point at the junction with a neighbouring link's surface (the elbow, the wrist):
  // that neighbour is the stated alternative. Also a proximal neighbour outside the
  // candidates: a body across the junction touches both, and the distal contact's torque
  // on the distal joint is what put the rule's link there.
  if (ambiguous == 0 && cc.isolation_junction_distance > 0.0) {
    double nearest = cc.isolation_junction_distance;
    for (const int l : {link - 1, link + 1}) {
      if (l < 1 || l > last_link) continue;
      const double d =
          distance_to_surface(cc, ws, l, sw.fits[static_cast<std::size_t>(link - 1)].point);
      if (d < nearest) {
        nearest = d;
        ambiguous = l;
      }
    }
  }
  sw.done = true;
  sw.result_age = sw.age;
  sw.link = static_cast<std::uint8_t>(link);
  sw.ambiguous_link = static_cast<std::uint8_t>(ambiguous);
  sw.best = sw.fits[static_cast<std::size_t>(link - 1)];
}

EstimatorNoise estimator_noise(const SensorModel& sensors, const Mat7& M,
                               const Cholesky<7>& M_factor, double dt) noexcept {
  EstimatorNoise e;
  e.gains = estimator_gains(sensors, M_factor, dt);
  e.q_sigma = measured_position_sigma(sensors);
  for (int j = 0; j < 7; ++j) {
    const double n2 = M.row(j).squaredNorm();
    if (n2 > 0.0) e.row_weights.row(j) = M.row(j).cwiseAbs2() / n2;
  }
  return e;
}

DetectionNoise detection_noise(const CollisionConfig& cc, bool euler, double qd_noise,
                               const Vec7& inertia_row_norm, double dt,
                               const EstimatorNoise* estimator) noexcept {
  DetectionNoise out;
  const bool filtered = estimator != nullptr && !estimator->gains.passthrough;
  if (!(dt > 0.0) || !(qd_noise > 0.0 || (filtered && estimator->q_sigma > 0.0))) return out;
  const double K = cc.detection_gain;
  const double a = euler ? 1.0 - K * dt : (1.0 - 0.5 * K * dt) / (1.0 + 0.5 * K * dt);
  const double g = euler ? K : K / (1.0 + 0.5 * K * dt);
  const double alpha = cc.impact_corner * dt / (1.0 + cc.impact_corner * dt);
  if (!filtered) {
    const NoiseGains n = noise_response(a, g, alpha, nullptr, 0, dt, 200000);
    out.residual = std::sqrt(n.residual2) * qd_noise * inertia_row_norm.cwiseAbs();
    out.impact = std::sqrt(n.impact2) * qd_noise * inertia_row_norm.cwiseAbs();
    return out;
  }
  // Per joint the filtered variance (sigma^2 G^2 of both channels), then row j's mix.
  Vec7 var_r = Vec7::Zero(), var_hp = Vec7::Zero();
  for (int i = 0; i < 7; ++i) {
    const JointEstimatorGains* k = &estimator->gains.joint[static_cast<std::size_t>(i)];
    const NoiseGains nq = noise_response(a, g, alpha, k, 0, dt, 200000);
    const NoiseGains nv = noise_response(a, g, alpha, k, 1, dt, 200000);
    const double sq2 = estimator->q_sigma * estimator->q_sigma, sv2 = qd_noise * qd_noise;
    var_r(i) = sq2 * nq.residual2 + sv2 * nv.residual2;
    var_hp(i) = sq2 * nq.impact2 + sv2 * nv.impact2;
  }
  for (int j = 0; j < 7; ++j) {
    const double m = std::abs(inertia_row_norm(j));
    out.residual(j) = m * std::sqrt(estimator->row_weights.row(j).dot(var_r));
    out.impact(j) = m * std::sqrt(estimator->row_weights.row(j).dot(var_hp));
  }
  return out;
}

Vec7 inertia_row_bound(const model::Params& mp) noexcept {
  Vec7 b = Vec7::Zero();
  model::Workspace w{};
  Vec7 q = Vec7::Zero();
  constexpr int kSteps = 7;
  for (int i = 0; i < kSteps * kSteps * kSteps * kSteps * kSteps; ++i) {
    int k = i;
    for (int j = 1; j <= 5; ++j) {
      const double f = static_cast<double>(k % kSteps) / (kSteps - 1);
      q[j] = mp.q_min[j] + f * (mp.q_max[j] - mp.q_min[j]);
      k /= kSteps;
    }
    model::update_dynamics(mp, w, q, Vec7::Zero());
    for (int j = 0; j < 7; ++j) b[j] = std::max(b[j], w.M.row(j).norm());
  }
  return b;
}

DetectionLevels set_noise_levels(CollisionConfig& cc, const SensorModel& sensors, bool euler,
                                 const model::Params& mp, const Vec7& row_bound, const Vec7& q_d,
                                 double dt, bool at_pose) noexcept {
  // The estimator's filter at the inertia of q_d (derive_detection_levels() reads it only
  // with sensors.estimator on).
  EstimatorNoise est;
  if (sensors.estimator) {
    model::Workspace w{};
    model::update_dynamics(mp, w, q_d, Vec7::Zero());
    Cholesky<7> M_factor;
    M_factor.compute(w.M);
    est = estimator_noise(sensors, w.M, M_factor, dt);
  }
  const DetectionLevels lv =
      derive_detection_levels(cc, sensors, ModelUncertainty{}, euler, row_bound, dt, &est);
  cc.residual_noise = lv.noise.residual;
  cc.impact_noise = lv.noise.impact;
  cc.noise_sigmas = lv.sigmas;
  cc.noise_row_bound = at_pose ? row_bound : Vec7::Zero();
  return lv;
}

double sigma_multiple(double false_alarms_per_hour, double dt, int signals) noexcept {
  constexpr double kMax = 20.0;
  if (!(false_alarms_per_hour > 0.0) || !(dt > 0.0) || signals < 1) return kMax;
  const double p = false_alarms_per_hour * dt / (3600.0 * static_cast<double>(signals));
  if (p >= 1.0) return 0.0;
  // P(|N(0,1)| > z) = erfc(z / sqrt 2), falling in z.
  double lo = 0.0, hi = kMax;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (std::erfc(mid / std::numbers::sqrt2) > p ? lo : hi) = mid;
  }
  return hi;
}

DetectionLevels derive_detection_levels(const CollisionConfig& cc, const SensorModel& sensors,
                                        const ModelUncertainty& model, bool euler,
                                        const Vec7& inertia_row_norm, double dt,
                                        const EstimatorNoise* estimator) noexcept {
  DetectionLevels out;
  // The 14 signals tested every cycle: |r_det,j| against the collision level and |r_hp,j|
  // against the impact level (the contact level raises no collision-class alarm); with the
  // velocity-window test its 7 more (kVelocityWindowSignals).
  out.sigmas = sigma_multiple(cc.false_alarms_per_hour, dt,
                              cc.velocity_window > 0 ? kVelocityWindowSignals : 14);
  out.noise = detection_noise(cc, euler, sensors.qd_noise, inertia_row_norm, dt,
                              sensors.estimator ? estimator : nullptr);
  out.inertia_error = model.mass_fraction;
  out.viscous_speed_margin = model.viscous;
  if (!(dt > 0.0)) return out;
  // r_hp's band pass in the firmware's discrete form (update_collision): r_det follows
  // -tau_ext through the observer's pole a with unit static gain, then r_hp = r_det - its
  // low pass (alpha). Its answer to a unit step (the peak) and to a unit ramp (the value it
  // settles to, per unit slope).
  const double K = cc.detection_gain;
  const double a = euler ? 1.0 - K * dt : (1.0 - 0.5 * K * dt) / (1.0 + 0.5 * K * dt);
  const double alpha = cc.impact_corner * dt / (1.0 + cc.impact_corner * dt);
  double rs = 0.0, ls = 0.0, rr = 0.0, lr = 0.0, peak = 0.0, ramp = 0.0;
  // 20 time constants of the slower pole (the low pass; configure() keeps w_c < K_det):
  // the ramp's answer settled to e^-20.
  const double settle = std::ceil(20.0 / (cc.impact_corner * dt));
  const int steps = settle < 1e6 ? static_cast<int>(settle) : 1000000;
  for (int k = 1; k <= steps; ++k) {
    rs = a * rs + (1.0 - a) * 1.0;
    ls += alpha * (rs - ls);
    peak = std::max(peak, rs - ls);
    rr = a * rr + (1.0 - a) * (static_cast<double>(k) * dt);
    lr += alpha * (rr - lr);
    ramp = rr - lr;
  }
  out.step_peak = peak;
  out.ramp_gain = ramp;
  const double ramp_slope =
      model.intended_ramp_time > 0.0 ? std::numbers::pi / (2.0 * model.intended_ramp_time) : 0.0;
  out.impact_model = 2.0 * peak * model.coulomb.cwiseAbs() + ramp * ramp_slope * cc.upper;
  return out;
}

Vec7 velocity_window_noise(const Vec7& main_gain, bool euler_observer, int window, int baseline,
                           int delay, double qd_noise, double dt) noexcept {
  if (!(qd_noise > 0.0) || !(dt > 0.0) || window < 1) return Vec7::Zero();
  // One noise sample n_0 = 1 on every joint (M = I: the joints are independent), through
  // the observer (r_k, the a_k of the window in velocity units) and W's recurrence, until
  // the observer's pole has decayed (40 time constants of the slowest gain).
  ObserverConfig oc{};
  oc.gain = main_gain;
  oc.discretization =
      euler_observer ? ObserverDiscretization::kEuler : ObserverDiscretization::kTrapezoid;
  const double k_min = std::max(main_gain.minCoeff(), 1e-3);
  const double settle = std::ceil(40.0 / (k_min * dt)) + window + baseline + delay + 2;
  const int steps = settle < 1e6 ? static_cast<int>(settle) : 1000000;
  MomentumObserver o{};
  observer_start(o, Mat7::Identity(), Vec7::Zero());
  VelocityWindow w{};
  Vec7 accel_prev = Vec7::Zero();  // a_(k-1): r of the last cycle
  Vec7 sum = Vec7::Zero();
  // Before the impulse the window is filled with zeros (a standstill without noise).
  for (int k = -(window + baseline + delay + 1); k < steps; ++k) {
    const Vec7 n = k == 0 ? Vec7::Ones() : Vec7::Zero();
    observer_update(oc, o, n, Vec7::Zero(), Vec7::Zero(), dt);
    Vec7 W;
    if (velocity_window_update(window, baseline, delay, w, n, accel_prev * dt, W) && k >= 0)
      sum += W.cwiseAbs2();
    accel_prev = o.r;
  }
  return qd_noise * sum.cwiseSqrt();
}

namespace {
// max_k |W_k| per joint for the unmodelled torque u(t) = shape(t) on every joint (M = I),
// from a standstill: the plant's velocity integrates u, the sensor shows it `delay` cycles
// late, the observer follows it, and the window predicts with the observer's r of the last
// cycle (velocity_window_noise()'s recurrence with a torque instead of a noise sample).
template <class Shape>
Vec7 velocity_window_peak(const ObserverConfig& oc, int window, int baseline, int delay, double dt,
                          double duration, const Shape& shape) noexcept {
  MomentumObserver o{};
  observer_start(o, Mat7::Identity(), Vec7::Zero());
  VelocityWindow w{};
  std::array<Vec7, VelocityWindow::kDelayRing> shown{};  // the plant's velocity, delayed
  for (Vec7& v : shown) v.setZero();
  Vec7 plant = Vec7::Zero(), accel_prev = Vec7::Zero(), peak = Vec7::Zero();
  const int lead = window + baseline + delay + 1;  // the window filled at rest first
  const double settle = std::ceil(duration / dt);
  const int steps = settle < 1e6 ? static_cast<int>(settle) : 1000000;
  constexpr int RD = VelocityWindow::kDelayRing;
  for (int k = -lead; k < steps; ++k) {
    const std::size_t slot = static_cast<std::size_t>((k + lead) % RD);
    shown[slot] = plant;
    const Vec7& measured = shown[static_cast<std::size_t>((k + lead - delay + RD) % RD)];
    observer_update(oc, o, measured, Vec7::Zero(), Vec7::Zero(), dt);
    Vec7 W;
    if (velocity_window_update(window, baseline, delay, w, measured, accel_prev * dt, W))
      peak = peak.cwiseMax(W.cwiseAbs());
    accel_prev = o.r;
    plant += Vec7::Constant(shape(static_cast<double>(k) * dt) * dt);
  }
  return peak;
}
}  // namespace

VelocityWindowModel velocity_window_model(const CollisionConfig& cc, const Vec7& main_gain,
                                          bool euler_observer, const ModelUncertainty& model,
                                          const SensorModel& sensors, double dt) noexcept {
  VelocityWindowModel out;
  if (cc.velocity_window < 1 || !(dt > 0.0)) return out;
  ObserverConfig oc{};
  oc.gain = main_gain;
  oc.discretization =
      euler_observer ? ObserverDiscretization::kEuler : ObserverDiscretization::kTrapezoid;
  const double k_min = std::max(main_gain.minCoeff(), 1e-3);
  const double T = std::max(model.intended_ramp_time, 0.0);
  // Until the observer has followed: 40 of its time constants after the ramp's end.
  const double duration = T + 40.0 / k_min;
  const int N = cc.velocity_window, L = cc.velocity_window_baseline, D = cc.velocity_window_delay;
  out.step_peak = velocity_window_peak(oc, N, L, D, dt, duration,
                                       [](double t) { return t >= 0.0 ? 1.0 : 0.0; });
  out.ramp_peak = velocity_window_peak(oc, N, L, D, dt, duration, [T](double t) {
    if (t < 0.0) return 0.0;
    if (t >= T) return 1.0;
    return 0.5 * (1.0 - std::cos(std::numbers::pi * t / T));
  });
  const double span = static_cast<double>(N) * dt;
  out.torque = cc.upper.cwiseProduct(out.ramp_peak) / span;
  out.friction = 2.0 * model.coulomb.cwiseAbs().cwiseProduct(out.step_peak) / span;
  out.margin = out.step_peak.maxCoeff() / span;
  out.stop_speed = std::max(
      sigma_multiple(cc.false_alarms_per_hour, dt, kVelocityWindowSignals) * sensors.qd_noise,
      kVelocityWindowStopFloor);
  return out;
}

VelocityWindowModel set_velocity_window_levels(CollisionConfig& cc, const Vec7& main_gain,
                                               bool euler_observer, const SensorModel& sensors,
                                               double dt) noexcept {
  if (cc.velocity_window < 1) return VelocityWindowModel{};
  const VelocityWindowModel wm =
      velocity_window_model(cc, main_gain, euler_observer, ModelUncertainty{}, sensors, dt);
  cc.velocity_window_torque = wm.torque;
  cc.velocity_window_friction = wm.friction;
  cc.velocity_window_margin = wm.margin;
  cc.velocity_window_stop_speed = wm.stop_speed;
  return wm;
}

}  // namespace lwrctl::firmware
