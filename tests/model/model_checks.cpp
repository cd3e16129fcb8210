#include "model_checks.hpp"

#include <algorithm>
#include <cmath>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacdotsolver.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarrayvel.hpp>

#include "dual_workspace.hpp"
#include "lwr4_gen.hpp"

namespace lwrctl::test {
namespace {

using model::Frame;
using model::Mat67;
using model::Vec3;
using model::Vec6;
using model::Vec7;

KDL::JntArray to_kdl(const Vec7& v, unsigned n = 7) {
  KDL::JntArray a(n);
  for (unsigned i = 0; i < n; ++i) a(i) = v(i);
  return a;
}

Vec7 to_eigen7(const KDL::JntArray& a) {
  Vec7 v;
  for (unsigned i = 0; i < 7; ++i) v(i) = a(i);
  return v;
}

Mat67 to_eigen67(const KDL::Jacobian& j) {
  Mat67 out = Mat67::Zero();
  for (unsigned r = 0; r < 6; ++r)
    for (unsigned c = 0; c < j.columns(); ++c) out(r, c) = j(r, c);
  return out;
}

Vec6 to_eigen(const KDL::Twist& t) {
  Vec6 v;
  v << t.vel.x(), t.vel.y(), t.vel.z(), t.rot.x(), t.rot.y(), t.rot.z();
  return v;
}

}  // namespace

struct ModelChecker::Impl {
  Impl(const KdlModel& k, const model::Params& p)
      : kdl(k),
        dyn(kdl.chain, kdl.gravity),
        fk(kdl.chain_tool),
        jac_tool(kdl.chain_tool),
        jac_wrist(kdl.chain_wrist),
        jdot_tool(kdl.chain_tool),
        jdot_wrist(kdl.chain_wrist),
        params(p) {}
  const KdlModel& kdl;
  KDL::ChainDynParam dyn;
  KDL::ChainFkSolverPos_recursive fk;
  KDL::ChainJntToJacSolver jac_tool, jac_wrist;
  KDL::ChainJntToJacDotSolver jdot_tool, jdot_wrist;
  model::Params params;
  model::Workspace ws, ws_plus, ws_minus;
  DualWorkspace dw;
};

ModelChecker::ModelChecker(const KdlModel& kdl) : ModelChecker(kdl, model::nominal_params()) {}
ModelChecker::ModelChecker(const KdlModel& kdl, const model::Params& params)
    : impl_(std::make_unique<Impl>(kdl, params)) {}
ModelChecker::~ModelChecker() = default;

KdlErrors ModelChecker::against_kdl(const State& s) {
  Impl& m = *impl_;
  KdlErrors e;
  model::update_dynamics(m.params, m.ws, s.q, s.qd);
  const KDL::JntArray q = to_kdl(s.q), qd = to_kdl(s.qd);

  KDL::JntSpaceInertiaMatrix H(7);
  m.dyn.JntToMass(q, H);
  e.mass = scaled_error(m.ws.M, to_eigen(H));
  KDL::JntArray cor(7), grav(7);
  m.dyn.JntToCoriolis(q, qd, cor);
  e.coriolis = scaled_error(Vec7(m.ws.C * s.qd), to_eigen7(cor));
  // The Christoffel C is the polarisation of the quadratic c(qd) = C(q, qd) qd: Gamma_ijk is
  // symmetric in (j, k), so C e_j = (c(qd + e_j) - c(qd - e_j)) / 4 (exact for a quadratic).
  model::Mat7 ck;
  for (unsigned j = 0; j < 7; ++j) {
    KDL::JntArray v = qd, cp(7), cm(7);
    v(j) += 1.0;
    m.dyn.JntToCoriolis(q, v, cp);
    v(j) -= 2.0;
    m.dyn.JntToCoriolis(q, v, cm);
    ck.col(j) = 0.25 * (to_eigen7(cp) - to_eigen7(cm));
  }
  e.coriolis_matrix = scaled_error(m.ws.C, ck);
  m.dyn.JntToGravity(q, grav);
  e.gravity = scaled_error(m.ws.g, to_eigen7(grav));

  KDL::Jacobian jt(7), jw(5);
  m.jac_tool.JntToJac(q, jt);
  m.jac_wrist.JntToJac(to_kdl(s.q, 5), jw);
  Mat67 J;
  model::point_jacobian(m.ws, Frame::kTool, Vec3::Zero(), J);
  e.jac_tool = scaled_error(J, to_eigen67(jt));
  model::point_jacobian(m.ws, Frame::kWrist, Vec3::Zero(), J);
  e.jac_wrist = scaled_error(J, to_eigen67(jw));

  KDL::Twist t;
  Vec6 b;
  m.jdot_tool.JntToJacDot(KDL::JntArrayVel(q, qd), t);
  model::point_jacobian_dot_qd(m.ws, Frame::kTool, Vec3::Zero(), b);
  e.jdot_qd_tool = scaled_error(b, to_eigen(t));
  m.jdot_wrist.JntToJacDot(KDL::JntArrayVel(to_kdl(s.q, 5), to_kdl(s.qd, 5)), t);
  model::point_jacobian_dot_qd(m.ws, Frame::kWrist, Vec3::Zero(), b);
  e.jdot_qd_wrist = scaled_error(b, to_eigen(t));
  KDL::Jacobian jd(7);
  m.jdot_tool.JntToJacDot(KDL::JntArrayVel(q, qd), jd);
  model::point_jacobian_dot(m.ws, Frame::kTool, Vec3::Zero(), J);
  e.jdot_tool = scaled_error(J, to_eigen67(jd));

  for (int k = 0; k < 8; ++k) {
    KDL::Frame f;
    m.fk.JntToCart(q, f, k + 1);
    const model::Pose& p = m.ws.frame[static_cast<std::size_t>(k)];
    model::Mat3 R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = f.M(r, c);
    const Vec3 pos(f.p.x(), f.p.y(), f.p.z());
    e.fk = std::max({e.fk, (p.R - R).cwiseAbs().maxCoeff(), (p.p - pos).cwiseAbs().maxCoeff()});
  }
  return e;
}

SelfErrors ModelChecker::against_itself(const State& s) {
  Impl& m = *impl_;
  SelfErrors e;
  model::update_dynamics(m.params, m.ws, s.q, s.qd);
  Vec7 tau;
  model::inverse_dynamics(m.params, m.ws_plus, s.q, s.qd, s.qdd, tau);
  e.rnea = scaled_error(tau, Vec7(m.ws.M * s.qdd + m.ws.C * s.qd + m.ws.g));

  // Central differences along qd: f(q + h qd) - f(q - h qd) / 2h = df/dt + O(h^2).
  constexpr double h = 1e-5;
  model::update_dynamics(m.params, m.ws_plus, s.q + h * s.qd, s.qd);
  model::update_dynamics(m.params, m.ws_minus, s.q - h * s.qd, s.qd);
  const model::Mat7 mdot = (m.ws_plus.M - m.ws_minus.M) / (2.0 * h);
  e.skew = scaled_error(model::Mat7(m.ws.C + m.ws.C.transpose()), mdot);

  // Exact derivatives along qd: dual numbers through the generated templates.
  for (int i = 0; i < 7; ++i) {
    m.dw.sin_q(i) = Dual(std::sin(s.q(i)), std::cos(s.q(i)) * s.qd(i));
    m.dw.cos_q(i) = Dual(std::cos(s.q(i)), -std::sin(s.q(i)) * s.qd(i));
    m.dw.qd(i) = Dual(s.qd(i));
  }
  DArr<3, 1> grav, zero, tip;
  for (int i = 0; i < 3; ++i) {
    grav(i) = Dual(m.params.gravity(i));
    tip(i) = Dual(m.params.tool_tip_in_flange(i));
  }
  model::gen::dynamics<Dual>(m.dw, grav);
  model::Mat7 mdot_exact;
  for (int r = 0; r < 7; ++r)
    for (int c = 0; c < 7; ++c) mdot_exact(r, c) = m.dw.M(r, c).d;
  e.skew_exact = scaled_error(model::Mat7(m.ws.C + m.ws.C.transpose()), mdot_exact);
  DArr<6, 7> jt, jw;
  model::gen::point_jacobian_7<Dual>(m.dw, tip, jt);
  model::gen::point_jacobian_5<Dual>(m.dw, zero, jw);
  for (Frame f : {Frame::kTool, Frame::kWrist}) {
    const DArr<6, 7>& jd = f == Frame::kTool ? jt : jw;
    Mat67 exact, jdot;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 7; ++c) exact(r, c) = jd(r, c).d;
    model::point_jacobian_dot(m.ws, f, Vec3::Zero(), jdot);
    e.jdot_exact = std::max(e.jdot_exact, scaled_error(jdot, exact));
  }

  for (Frame f : {Frame::kTool, Frame::kWrist}) {
    Mat67 jp, jm, jdot;
    model::point_jacobian(m.ws_plus, f, Vec3::Zero(), jp);
    model::point_jacobian(m.ws_minus, f, Vec3::Zero(), jm);
    model::point_jacobian_dot(m.ws, f, Vec3::Zero(), jdot);
    const Mat67 fd = (jp - jm) / (2.0 * h);
    (f == Frame::kTool ? e.jdot_fd_tool : e.jdot_fd_wrist) = scaled_error(jdot, fd);
    Vec6 b;
    model::point_jacobian_dot_qd(m.ws, f, Vec3::Zero(), b);
    e.jdot_qd_consistency = std::max(e.jdot_qd_consistency, scaled_error(b, Vec6(jdot * s.qd)));
  }
  return e;
}

}  // namespace lwrctl::test
