// Cross-check of the two independent implementations: the Bullet plant (Featherstone
// ABA, built at run time from model/lwr4.json) against the generated analytic model.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/sim/description.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {
namespace {

Vec7 random_vec(std::mt19937_64& rng, double span) {
  std::uniform_real_distribution<double> u(-span, span);
  Vec7 v;
  for (int i = 0; i < 7; ++i) v[i] = u(rng);
  return v;
}

TEST(PlantVsModel, AccelerationEqualsMinvTauMinusCqdMinusG) {
  const RobotDescription d = load_description(default_description_path());
  const model::Params mp = model::nominal_params();
  model::Workspace ws{};
  Plant plant(d, PlantOptions{});
  std::mt19937_64 rng(2024);
  double worst = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const Vec7 q = random_vec(rng, 1.5), qd = random_vec(rng, 1.5), tau = random_vec(rng, 10);
    model::update_dynamics(mp, ws, q, qd);
    const Vec7 expected = ws.M.ldlt().solve(tau - ws.C * qd - ws.g);
    plant.reset(q, qd);
    plant.step(tau);
    // Bullet integrates qd_{k+1} = qd_k + dt qdd(q_k, qd_k): the difference quotient
    // is the articulated-body acceleration at the initial state.
    const double err = (plant.qdd() - expected).norm() / (1 + expected.norm());
    worst = std::max(worst, err);
    EXPECT_LT(err, 1e-6) << "trial " << trial;
  }
  RecordProperty("worst_relative_qdd_error", std::to_string(worst));
}

TEST(PlantVsModel, ModelGravityHoldsThePlantStill) {
  const RobotDescription d = load_description(default_description_path());
  const model::Params mp = model::nominal_params();
  model::Workspace ws{};
  Plant plant(d, PlantOptions{});
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 5; ++trial) {
    const Vec7 q0 = random_vec(rng, 1.5);
    plant.reset(q0, Vec7::Zero());
    for (int k = 0; k < 1000; ++k) {
      model::update_dynamics(mp, ws, plant.q(), Vec7::Zero());
      plant.step(ws.g);
    }
    EXPECT_LT((plant.q() - q0).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(PlantVsModel, KinematicsAndJacobiansAgree) {
  const RobotDescription d = load_description(default_description_path());
  const model::Params mp = model::nominal_params();
  model::Workspace ws{};
  Plant plant(d, PlantOptions{});
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec7 q = random_vec(rng, 2.0);
    plant.reset(q, Vec7::Zero());
    model::update_kinematics(mp, ws, q);
    EXPECT_LT((ws.frame[model::index(model::Frame::kTool)].p - plant.tool_tip()).norm(), 1e-12);
    for (int link = 1; link <= 7; ++link) {
      const Pose f = plant.frame(link);
      const auto& mf = ws.frame[static_cast<std::size_t>(link - 1)];
      EXPECT_LT((mf.R - f.R).norm(), 1e-12);
      EXPECT_LT((mf.p - f.p).norm(), 1e-12);
      const Vec3 offset(0.01, -0.02, 0.03);
      Mat67 Jm;
      model::point_jacobian(ws, static_cast<model::Frame>(link - 1), offset, Jm);
      EXPECT_LT((Jm - plant.point_jacobian(link, offset)).norm(), 1e-12) << "link " << link;
    }
  }
}

}  // namespace
}  // namespace lwrctl::sim
