// KDL chains and dynamics terms of the reference implementation (see controller.hpp).
#include <kdl/frames.hpp>
#include <kdl/jntarrayvel.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>
#include <kdl/segment.hpp>
#include <stdexcept>

#include "lwrctl/model_file/params_file.hpp"
#include "lwrctl/reference/controller.hpp"

namespace lwrctl::reference {

namespace {

Eigen::VectorXd vec7(const model_file::Vec7& v) {
  Eigen::VectorXd out(7);
  for (std::size_t i = 0; i < 7; ++i) out(static_cast<Eigen::Index>(i)) = v[i];
  return out;
}

Eigen::MatrixXd to_eigen(const KDL::Jacobian& J, int cols) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(6, cols);
  out.leftCols(J.columns()) = J.data;
  return out;
}

}  // namespace

// The chains are built here, not taken from the model tests' KDL reference
// (tests/model/kdl_reference.cpp builds its own from the same file): this implementation
// is independent of everything it checks and shares only the parameter file's reader.
Robot load_robot(const std::string& json_path) {
  const model_file::ParamsFile p = model_file::read_params_file(json_path);
  Robot r;
  for (std::size_t i = 0; i < 7; ++i) {
    const model_file::DhRow& d = p.dh[i];
    const model_file::Link& l = p.links[i];
    const model_file::Inertia& I = l.inertia_about_com;
    // Standard DH: T_i = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); KDL's segment
    // pose is Rz(q) * f_tip, so f_tip = DH(a, alpha, d, theta_offset). The segment
    // inertia is expressed in the segment tip frame, i.e. DH frame i, like the file's.
    const KDL::Frame f = KDL::Frame::DH(d.a, d.alpha, d.d, d.theta_offset);
    const KDL::RigidBodyInertia inertia(l.mass, KDL::Vector(l.com[0], l.com[1], l.com[2]),
                                        KDL::RotationalInertia(I.xx, I.yy, I.zz, I.xy, I.xz, I.yz));
    const KDL::Segment seg("link" + std::to_string(i + 1), KDL::Joint(KDL::Joint::RotZ), f, inertia);
    r.tip_chain.addSegment(seg);
    if (i < 5) r.wrist_chain.addSegment(seg);
  }
  const model_file::Vec3& t = p.tool_tip_in_flange;
  r.tip_chain.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::None),
                                      KDL::Frame(KDL::Vector(t[0], t[1], t[2]))));
  r.gravity = Eigen::Vector3d(p.gravity[0], p.gravity[1], p.gravity[2]);
  r.q_max = vec7(p.limits.q_max);
  r.q_min = -r.q_max;
  r.qd_max = vec7(p.limits.qd_max);
  r.tau_max = vec7(p.limits.tau_max);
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
