// The generated model against Orocos KDL built from the same parameter file, and against
// itself (docs/model.md, "Verification"). 1000 seeded random states within the limits.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include <Eigen/Cholesky>
#include <kdl/chainjnttojacdotsolver.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarrayvel.hpp>
#include <kdl/segment.hpp>

#include "kdl_reference.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "model_checks.hpp"

namespace lwrctl::test {
namespace {

using model::Frame;
using model::Mat67;
using model::Vec3;
using model::Vec6;
using model::Vec7;

constexpr int kStates = 1000;
constexpr std::uint64_t kSeed = 20190085;
// Agreement with KDL: both are double-precision evaluations of the same model, so the
// issue's bound 1e-9 (measure: model_checks.hpp) leaves 5 orders of magnitude for round-off.
constexpr double kKdlTol = 1e-9;

class ModelVsKdl : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { kdl_ = new KdlModel(load_kdl_model(model_params_path())); }
  static void TearDownTestSuite() {
    delete kdl_;
    kdl_ = nullptr;
  }
  static KdlModel* kdl_;
};
KdlModel* ModelVsKdl::kdl_ = nullptr;

TEST_F(ModelVsKdl, ParameterFileMatchesGeneratedConstants) {
  const model::Params p = model::nominal_params();
  EXPECT_NEAR((p.q_max - kdl_->q_max).cwiseAbs().maxCoeff(), 0.0, 1e-15);
  EXPECT_NEAR((p.qd_max - kdl_->qd_max).cwiseAbs().maxCoeff(), 0.0, 1e-15);
  EXPECT_NEAR((p.tool_tip_in_flange - kdl_->tool_tip_in_flange).cwiseAbs().maxCoeff(), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(p.gravity.z(), kdl_->gravity.z());
  EXPECT_TRUE(((p.q_min + p.q_max).array() == 0.0).all());
}

TEST_F(ModelVsKdl, AllQuantitiesOnRandomStates) {
  ModelChecker checker(*kdl_);
  StateSampler sampler(*kdl_, kSeed);
  KdlErrors worst;
  for (int n = 0; n < kStates; ++n) {
    const State s = sampler.next();
    const KdlErrors e = checker.against_kdl(s);
    SCOPED_TRACE(::testing::Message() << "state " << n << " q = " << s.q.transpose()
                                      << " qd = " << s.qd.transpose());
    ASSERT_LE(e.mass, kKdlTol);
    ASSERT_LE(e.coriolis, kKdlTol);
    ASSERT_LE(e.coriolis_matrix, kKdlTol);
    ASSERT_LE(e.gravity, kKdlTol);
    ASSERT_LE(e.jac_tool, kKdlTol);
    ASSERT_LE(e.jac_wrist, kKdlTol);
    ASSERT_LE(e.jdot_qd_tool, kKdlTol);
    ASSERT_LE(e.jdot_qd_wrist, kKdlTol);
    ASSERT_LE(e.jdot_tool, kKdlTol);
    ASSERT_LE(e.fk, kKdlTol);
    worst.mass = std::max(worst.mass, e.mass);
    worst.coriolis = std::max(worst.coriolis, e.coriolis);
    worst.jdot_qd_tool = std::max(worst.jdot_qd_tool, e.jdot_qd_tool);
  }
  RecordProperty("max_error_M", std::to_string(worst.mass));
  RecordProperty("max_error_Cqd", std::to_string(worst.coriolis));
}

// Jacobian and Jdot*qd of random points on every frame, against a KDL chain cut after that
// frame's segment plus a fixed segment carrying the offset.
TEST_F(ModelVsKdl, PointJacobiansOnEveryFrameWithOffsets) {
  const model::Params params = model::nominal_params();
  model::Workspace ws;
  StateSampler sampler(*kdl_, kSeed + 1);
  std::mt19937_64 rng(kSeed + 2);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int n = 0; n < 200; ++n) {
    const State s = sampler.next();
    const auto k = static_cast<unsigned>(n % 8);  // Frame index, kTool = 7
    const Vec3 offset(u(rng), u(rng), u(rng));
    const unsigned nseg = k < 7 ? k + 1 : 7;
    KDL::Chain chain;
    for (unsigned i = 0; i < nseg; ++i) chain.addSegment(kdl_->chain.getSegment(i));
    Vec3 off = offset;
    if (k == 7) off += kdl_->tool_tip_in_flange;
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None), KDL::Frame(KDL::Vector(off.x(), off.y(), off.z()))));
    KDL::JntArray q(nseg), qd(nseg);
    for (unsigned i = 0; i < nseg; ++i) {
      q(i) = s.q(i);
      qd(i) = s.qd(i);
    }
    KDL::Jacobian jk(nseg);
    KDL::ChainJntToJacSolver(chain).JntToJac(q, jk);
    KDL::Twist t;
    KDL::ChainJntToJacDotSolver(chain).JntToJacDot(KDL::JntArrayVel(q, qd), t);
    Mat67 ref = Mat67::Zero();
    for (unsigned r = 0; r < 6; ++r)
      for (unsigned c = 0; c < nseg; ++c) ref(r, c) = jk(r, c);
    Vec6 bref;
    bref << t.vel.x(), t.vel.y(), t.vel.z(), t.rot.x(), t.rot.y(), t.rot.z();

    model::update_dynamics(params, ws, s.q, s.qd);
    const auto frame = static_cast<Frame>(k);
    Mat67 J;
    Vec6 b;
    model::point_jacobian(ws, frame, offset, J);
    model::point_jacobian_dot_qd(ws, frame, offset, b);
    SCOPED_TRACE(::testing::Message() << "frame index " << k << " state " << n);
    ASSERT_LE(scaled_error(J, ref), kKdlTol);
    ASSERT_LE(scaled_error(b, bref), kKdlTol);
  }
}

// Params::gravity and Params::tool_tip_in_flange are run-time inputs, not baked constants.
TEST_F(ModelVsKdl, RunTimeGravityAndToolTip) {
  model::Params params = model::nominal_params();
  params.gravity = Vec3(1.5, -2.0, -9.0);  // a tilted mounting
  params.tool_tip_in_flange = Vec3(0.01, -0.02, 0.12);
  KdlModel k = *kdl_;
  k.gravity = KDL::Vector(params.gravity.x(), params.gravity.y(), params.gravity.z());
  k.tool_tip_in_flange = params.tool_tip_in_flange;
  k.chain_tool = KDL::Chain();
  for (unsigned i = 0; i < 7; ++i) k.chain_tool.addSegment(k.chain.getSegment(i));
  const Vec3& t = params.tool_tip_in_flange;
  k.chain_tool.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None), KDL::Frame(KDL::Vector(t.x(), t.y(), t.z()))));
  ModelChecker checker(k, params);
  StateSampler sampler(k, kSeed + 5);
  for (int n = 0; n < 200; ++n) {
    const KdlErrors e = checker.against_kdl(sampler.next());
    ASSERT_LE(e.gravity, kKdlTol) << "state " << n;
    ASSERT_LE(e.jac_tool, kKdlTol) << "state " << n;
    ASSERT_LE(e.jdot_qd_tool, kKdlTol) << "state " << n;
    ASSERT_LE(e.fk, kKdlTol) << "state " << n;
  }
}

TEST_F(ModelVsKdl, SelfConsistencyOnRandomStates) {
  ModelChecker checker(*kdl_);
  StateSampler sampler(*kdl_, kSeed + 3);
  for (int n = 0; n < kStates; ++n) {
    const State s = sampler.next();
    const SelfErrors e = checker.against_itself(s);
    SCOPED_TRACE(::testing::Message() << "state " << n);
    // Same algebra evaluated two ways: round-off only.
    ASSERT_LE(e.rnea, 1e-12);
    ASSERT_LE(e.jdot_qd_consistency, 1e-12);
    ASSERT_LE(e.skew_exact, 1e-12);
    ASSERT_LE(e.jdot_exact, 1e-12);
    // Central differences, h = 1e-5: truncation ~h^2/6 |f'''| ~ 1e-11, cancellation
    // ~eps |f| / h ~ 1e-11 (relative to the norm); 1e-8 bounds both with margin.
    ASSERT_LE(e.skew, 1e-8);
    ASSERT_LE(e.jdot_fd_tool, 1e-8);
    ASSERT_LE(e.jdot_fd_wrist, 1e-8);
  }
}

TEST_F(ModelVsKdl, InertiaIsSymmetricPositiveDefinite) {
  const model::Params params = model::nominal_params();
  model::Workspace ws;
  StateSampler sampler(*kdl_, kSeed + 4);
  for (int n = 0; n < kStates; ++n) {
    const State s = sampler.next();
    model::update_dynamics(params, ws, s.q, s.qd);
    ASSERT_EQ((ws.M - ws.M.transpose()).cwiseAbs().maxCoeff(), 0.0);
    Eigen::LLT<model::Mat7> llt(ws.M);
    ASSERT_EQ(llt.info(), Eigen::Success);
  }
}

// The DH table is the paper's: at its q = {0, pi/6, 0, -pi/2, 0, pi/3, 0} the flange is at
// (-0.5377, 0, 0.3839) pointing straight down and the wrist point at (-0.5377, 0, 0.4619)
// (Case I target x_d1 = [-0.5378, 0]). The paper gives 4 decimals.
TEST(ModelDh, PaperConfiguration) {
  const model::Params params = model::nominal_params();
  model::Workspace ws;
  const double pi = std::numbers::pi;
  Vec7 q;
  q << 0, pi / 6, 0, -pi / 2, 0, pi / 3, 0;
  model::update_kinematics(params, ws, q);
  const model::Pose& flange = ws.frame[model::index(Frame::kFlange)];
  const model::Pose& wrist = ws.frame[model::index(Frame::kWrist)];
  EXPECT_NEAR(flange.p.x(), -0.5377, 5e-5);
  EXPECT_NEAR(flange.p.y(), 0.0, 1e-12);
  EXPECT_NEAR(flange.p.z(), 0.3839, 5e-5);
  EXPECT_NEAR((flange.R.col(2) - Vec3(0, 0, -1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(wrist.p.x(), -0.5377, 5e-5);
  EXPECT_NEAR(wrist.p.y(), 0.0, 1e-12);
  EXPECT_NEAR(wrist.p.z(), 0.4619, 5e-5);
  const model::Pose& tool = ws.frame[model::index(Frame::kTool)];
  EXPECT_NEAR((tool.p - (flange.p + params.tool_tip_in_flange.z() * Vec3(0, 0, -1))).norm(), 0.0, 1e-12);
}

TEST(ModelDh, KinematicsOnlyMatchesDynamicsUpdate) {
  const model::Params params = model::nominal_params();
  model::Workspace a, b;
  Vec7 q, qd;
  q << 0.3, -0.7, 1.1, 1.4, -2.0, 0.5, 2.5;
  qd.setConstant(0.4);
  model::update_kinematics(params, a, q);
  model::update_dynamics(params, b, q, qd);
  for (std::size_t k = 0; k < model::kNumFrames; ++k) {
    // Two separately cse'd programs of the same expressions: equal up to round-off.
    EXPECT_LE((a.frame[k].R - b.frame[k].R).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LE((a.frame[k].p - b.frame[k].p).cwiseAbs().maxCoeff(), 1e-15);
  }
}

// The fused task-point program (issue 23) against the per-point functions (themselves
// checked against KDL above): the same J and Jdot of the tool tip and the wrist point.
TEST(ModelJacobians, TaskPointsMatchPointFunctions) {
  const model::Params params = model::nominal_params();
  model::Workspace ws;
  Vec7 q, qd;
  for (int trial = 0; trial < 20; ++trial) {
    for (Eigen::Index j = 0; j < 7; ++j) {
      q(j) = std::sin(1.7 * static_cast<double>(trial + 1) + 0.9 * static_cast<double>(j)) * 2.0;
      qd(j) = std::cos(0.6 * static_cast<double>(trial) + 1.3 * static_cast<double>(j)) * 1.5;
    }
    model::update_dynamics(params, ws, q, qd);
    Mat67 Jt, Jdt, Jw, Jdw, Rt, Rdt, Rw, Rdw;
    model::task_point_jacobians(ws, Jt, Jdt, Jw, Jdw);
    model::point_jacobian(ws, Frame::kTool, Vec3::Zero(), Rt);
    model::point_jacobian_dot(ws, Frame::kTool, Vec3::Zero(), Rdt);
    model::point_jacobian(ws, Frame::kWrist, Vec3::Zero(), Rw);
    model::point_jacobian_dot(ws, Frame::kWrist, Vec3::Zero(), Rdw);
    EXPECT_LE((Jt - Rt).cwiseAbs().maxCoeff(), 1e-14) << trial;
    EXPECT_LE((Jdt - Rdt).cwiseAbs().maxCoeff(), 1e-13) << trial;
    EXPECT_LE((Jw - Rw).cwiseAbs().maxCoeff(), 1e-14) << trial;
    EXPECT_LE((Jdw - Rdw).cwiseAbs().maxCoeff(), 1e-13) << trial;
  }
}

}  // namespace
}  // namespace lwrctl::test
