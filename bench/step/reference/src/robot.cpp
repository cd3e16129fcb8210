// KDL chains and dynamics terms of the reference implementation (see controller.hpp).
#include <cmath>
#include <fstream>
#include <kdl/frames.hpp>
#include <kdl/jntarrayvel.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>
#include <kdl/segment.hpp>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>

#include "lwrctl/reference/controller.hpp"

namespace lwrctl::reference {

namespace {

// The parameter file writes alpha as text ("pi/2", "-pi/2", "0") or as a number.
double parse_angle(const nlohmann::json& v) {
  if (v.is_number()) return v.get<double>();
  std::string s = v.get<std::string>();
  double sign = 1.0;
  if (!s.empty() && s[0] == '-') {
    sign = -1.0;
    s = s.substr(1);
  }
  if (s.rfind("pi", 0) == 0) {
    double value = std::numbers::pi;
    if (s.size() > 2) {
      if (s[2] != '/') throw std::runtime_error("lwr4.json: cannot parse angle " + s);
      value /= std::stod(s.substr(3));
    }
    return sign * value;
  }
  return sign * std::stod(s);
}

Eigen::VectorXd vec7(const nlohmann::json& v, double scale) {
  Eigen::VectorXd out(7);
  for (int i = 0; i < 7; ++i) out(i) = scale * v.at(static_cast<std::size_t>(i)).get<double>();
  return out;
}

Eigen::MatrixXd to_eigen(const KDL::Jacobian& J, int cols) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(6, cols);
  out.leftCols(J.columns()) = J.data;
  return out;
}

}  // namespace

Robot load_robot(const std::string& json_path) {
  std::ifstream in(json_path);
  if (!in) throw std::runtime_error("cannot open " + json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& dh = j.at("dh");
  const auto& links = j.at("links");
  if (dh.size() != 7 || links.size() != 7) throw std::runtime_error("lwr4.json: expected 7 links");
  Robot r;
  for (std::size_t i = 0; i < 7; ++i) {
    const auto& d = dh[i];
    const auto& l = links[i];
    const auto& c = l.at("com");
    const auto& I = l.at("inertia_about_com");
    // Standard DH: T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); KDL's segment
    // pose is Rz(q) * f_tip, so f_tip = DH(a, alpha, d, theta_offset). The segment
    // inertia is expressed in the segment tip frame, i.e. DH frame i, like the file's.
    const KDL::Frame f = KDL::Frame::DH(d.at("a").get<double>(), parse_angle(d.at("alpha")),
                                        d.at("d").get<double>(), d.at("theta_offset").get<double>());
    const KDL::RigidBodyInertia inertia(
        l.at("mass").get<double>(),
        KDL::Vector(c[0].get<double>(), c[1].get<double>(), c[2].get<double>()),
        KDL::RotationalInertia(I.at("xx").get<double>(), I.at("yy").get<double>(),
                               I.at("zz").get<double>(), I.at("xy").get<double>(),
                               I.at("xz").get<double>(), I.at("yz").get<double>()));
    const KDL::Segment seg("link" + std::to_string(i + 1), KDL::Joint(KDL::Joint::RotZ), f, inertia);
    r.tip_chain.addSegment(seg);
    if (i < 5) r.wrist_chain.addSegment(seg);
  }
  const auto& t = j.at("tool_tip_in_flange");
  r.tip_chain.addSegment(KDL::Segment(
      "tool", KDL::Joint(KDL::Joint::None),
      KDL::Frame(KDL::Vector(t[0].get<double>(), t[1].get<double>(), t[2].get<double>()))));
  const auto& g = j.at("gravity");
  r.gravity = Eigen::Vector3d(g[0].get<double>(), g[1].get<double>(), g[2].get<double>());
  const auto& lim = j.at("limits");
  const double deg = std::numbers::pi / 180.0;
  r.q_max = vec7(lim.at("position_deg"), deg);
  r.q_min = -r.q_max;
  r.qd_max = vec7(lim.at("velocity_deg_s"), deg);
  r.tau_max = vec7(lim.at("torque_nm"), 1.0);
  return r;
}

Dynamics::Dynamics(const Robot& robot)
    : dyn_(robot.tip_chain, KDL::Vector(robot.gravity(0), robot.gravity(1), robot.gravity(2))),
      fk_tip_(robot.tip_chain),
      fk_wrist_(robot.wrist_chain),
      jac_tip_(robot.tip_chain),
      jac_wrist_(robot.wrist_chain),
      jacdot_tip_(robot.tip_chain),
      jacdot_wrist_(robot.wrist_chain) {
  // Hybrid representation: base-frame axes, reference point at the chain's end,
  // i.e. the time derivative of the geometric point Jacobian.
  jacdot_tip_.setHybridRepresentation();
  jacdot_wrist_.setHybridRepresentation();
}

Eigen::VectorXd Dynamics::coriolis_vector(const Eigen::VectorXd& q, const Eigen::VectorXd& v) {
  KDL::JntArray kq(7), kv(7), c(7);
  kq.data = q;
  kv.data = v;
  if (dyn_.JntToCoriolis(kq, kv, c) < 0) throw std::runtime_error("KDL JntToCoriolis failed");
  return c.data;
}

Eigen::MatrixXd Dynamics::coriolis_matrix(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) {
  Eigen::MatrixXd C(7, 7);
  for (int j = 0; j < 7; ++j) {
    Eigen::VectorXd e = Eigen::VectorXd::Zero(7);
    e(j) = 1.0;
    C.col(j) = (coriolis_vector(q, qd + e) - coriolis_vector(q, qd - e)) / 4.0;
  }
  return C;
}

void Dynamics::compute(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, ModelTerms& out) {
  KDL::JntArray kq(7);
  kq.data = q;
  KDL::JntSpaceInertiaMatrix H(7);
  if (dyn_.JntToMass(kq, H) < 0) throw std::runtime_error("KDL JntToMass failed");
  out.M = H.data;
  KDL::JntArray g(7);
  if (dyn_.JntToGravity(kq, g) < 0) throw std::runtime_error("KDL JntToGravity failed");
  out.g = g.data;
  out.C = coriolis_matrix(q, qd);
  out.Mdot = out.C + out.C.transpose();

  KDL::Frame tip, wrist;
  KDL::JntArray kq5(5);
  kq5.data = q.head(5);
  if (fk_tip_.JntToCart(kq, tip) < 0 || fk_wrist_.JntToCart(kq5, wrist) < 0)
    throw std::runtime_error("KDL FK failed");
  out.p_tip = Eigen::Vector3d(tip.p.x(), tip.p.y(), tip.p.z());
  out.p_wrist = Eigen::Vector3d(wrist.p.x(), wrist.p.y(), wrist.p.z());
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.R_tip(r, c) = tip.M(r, c);

  KDL::Jacobian J7(7), J5(5), Jd7(7), Jd5(5);
  if (jac_tip_.JntToJac(kq, J7) < 0 || jac_wrist_.JntToJac(kq5, J5) < 0)
    throw std::runtime_error("KDL Jacobian failed");
  KDL::JntArrayVel qv7(7), qv5(5);
  qv7.q.data = q;
  qv7.qdot.data = qd;
  qv5.q.data = q.head(5);
  qv5.qdot.data = qd.head(5);
  if (jacdot_tip_.JntToJacDot(qv7, Jd7) < 0 || jacdot_wrist_.JntToJacDot(qv5, Jd5) < 0)
    throw std::runtime_error("KDL Jacobian derivative failed");
  out.J_tip = to_eigen(J7, 7);
  out.J_wrist = to_eigen(J5, 7);
  out.Jdot_tip = to_eigen(Jd7, 7);
  out.Jdot_wrist = to_eigen(Jd5, 7);
}

}  // namespace lwrctl::reference
