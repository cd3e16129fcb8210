// The Bullet plant against an independent evaluation from the DH table (the sim's own
// FK, a composite-rigid-body mass matrix and the potential energy written here).
#include "lwrctl/sim/plant.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "lwrctl/sim/description.hpp"

namespace lwrctl::sim {
namespace {

RobotDescription desc() { return load_description(default_description_path()); }

Vec7 random_q(std::mt19937_64& rng, double span = 1.5) {
  std::uniform_real_distribution<double> u(-span, span);
  Vec7 q;
  for (int i = 0; i < 7; ++i) q[i] = u(rng);
  return q;
}

struct Independent {
  Eigen::Matrix<double, 7, 7> M;
  double potential = 0;
};

// M = sum_k m_k Jv_k^T Jv_k + Jw_k^T I_k Jw_k, U = -sum_k m_k g . c_k, from the DH table.
Independent independent(const RobotDescription& d, const Vec7& q) {
  const auto t = dh_forward(d, q);
  Independent r;
  r.M.setZero();
  for (std::size_t k = 0; k < 7; ++k) {
    const Mat3 R = t[k + 1].block<3, 3>(0, 0);
    const Vec3 c = R * d.links[k].com + t[k + 1].block<3, 1>(0, 3);
    Eigen::Matrix<double, 3, 7> Jv = Eigen::Matrix<double, 3, 7>::Zero(), Jw = Jv;
    for (std::size_t j = 0; j <= k; ++j) {
      const Vec3 z = t[j].block<3, 1>(0, 2), o = t[j].block<3, 1>(0, 3);
      Jv.col(static_cast<Eigen::Index>(j)) = z.cross(c - o);
      Jw.col(static_cast<Eigen::Index>(j)) = z;
    }
    const Mat3 I = R * d.links[k].inertia_about_com * R.transpose();
    r.M += d.links[k].mass * Jv.transpose() * Jv + Jw.transpose() * I * Jw;
    r.potential -= d.links[k].mass * d.gravity.dot(c);
  }
  return r;
}

TEST(Plant, FramesComAndInertiaMatchTheDhTable) {
  const RobotDescription d = desc();
  Plant plant(d, PlantOptions{});
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec7 q = random_q(rng);
    plant.reset(q, Vec7::Zero());
    const auto t = dh_forward(d, q);
    for (int i = 1; i <= 7; ++i) {
      const Pose f = plant.frame(i);
      const std::size_t k = static_cast<std::size_t>(i - 1);
      EXPECT_LT((f.R - t[k + 1].block<3, 3>(0, 0)).norm(), 1e-12) << "frame " << i;
      EXPECT_LT((f.p - t[k + 1].block<3, 1>(0, 3)).norm(), 1e-12) << "frame " << i;
      // The principal-axis link frame Bullet uses must reproduce the file's tensor.
      const Mat3 R = t[k + 1].block<3, 3>(0, 0);
      const Mat3 I_expected = R * d.links[k].inertia_about_com * R.transpose();
      EXPECT_LT((plant.link_inertia_world(i) - I_expected).norm(), 1e-12) << "link " << i;
      const Vec3 c_expected = R * d.links[k].com + t[k + 1].block<3, 1>(0, 3);
      EXPECT_LT((plant.link_com(i) - c_expected).norm(), 1e-12) << "link " << i;
      EXPECT_DOUBLE_EQ(plant.link_mass(i), d.links[k].mass);
    }
    const Vec3 tip = t[7].block<3, 3>(0, 0) * d.tool_tip_in_flange + t[7].block<3, 1>(0, 3);
    EXPECT_LT((plant.tool_tip() - tip).norm(), 1e-12);
  }
}

TEST(Plant, NoDampingGyroOnNoMotorsOrLimits) {
  Plant plant(desc(), PlantOptions{});
  EXPECT_EQ(plant.linear_damping(), 0.0);
  EXPECT_EQ(plant.angular_damping(), 0.0);
  EXPECT_TRUE(plant.gyro_term());
  EXPECT_EQ(plant.num_multibody_constraints(), 0);
  PlantOptions o;
  o.mismatch.coulomb << 1, 1, 0, 0, 0, 0, 0.1;
  Plant with_friction(desc(), o);
  EXPECT_EQ(with_friction.num_multibody_constraints(), 3);
}

TEST(Plant, GravityTorqueHoldsTheArmStill) {
  const RobotDescription d = desc();
  Plant plant(d, PlantOptions{});
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 5; ++trial) {
    const Vec7 q0 = random_q(rng);
    plant.reset(q0, Vec7::Zero());
    for (int k = 0; k < 500; ++k) plant.step(static_gravity_torque(d, plant.q()));
    EXPECT_LT((plant.q() - q0).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial;
    EXPECT_LT(plant.qd().cwiseAbs().maxCoeff(), 1e-5);
    // Without the gravity torque the arm falls: the test can fail.
    plant.reset(q0, Vec7::Zero());
    plant.step(Vec7::Zero());
    EXPECT_GT(plant.qdd().norm(), 0.1);
  }
}

TEST(Plant, AccelerationMatchesIndependentMassMatrix) {
  const RobotDescription d = desc();
  Plant plant(d, PlantOptions{});
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-5, 5);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec7 q = random_q(rng);
    Vec7 tau;
    for (int i = 0; i < 7; ++i) tau[i] = u(rng);
    plant.reset(q, Vec7::Zero());  // qd = 0: M qdd = tau - g exactly
    plant.step(tau + static_gravity_torque(d, q));
    const Vec7 expected = independent(d, q).M.ldlt().solve(tau);
    EXPECT_LT((plant.qdd() - expected).norm(), 1e-6 * (1 + expected.norm())) << "trial " << trial;
  }
}

TEST(Plant, FreeMotionConservesEnergy) {
  // Coriolis and gyroscopic terms: with tau = 0 the total energy is constant; Bullet's
  // semi-implicit Euler drifts by O(dt), so the drift must shrink with the step. A wrong
  // velocity term would give a drift that does not go away with dt.
  const RobotDescription d = desc();
  Vec7 q0, qd0;
  q0 << 0.3, 0.8, -0.4, -1.2, 0.5, 0.9, 0.2;
  qd0 << 0.5, -0.4, 0.8, 0.6, -1.0, 1.2, 2.0;
  auto drift = [&](double dt) {
    PlantOptions o;
    o.dt = dt;
    Plant plant(d, o);
    plant.reset(q0, qd0);
    auto energy = [&] {
      const Independent e = independent(d, plant.q());
      const Vec7 v = plant.qd();
      return 0.5 * v.dot(e.M * v) + e.potential;
    };
    const double e0 = energy();
    double worst = 0;
    for (int k = 0; k < static_cast<int>(0.3 / dt); ++k) {
      plant.step(Vec7::Zero());
      worst = std::max(worst, std::abs(energy() - e0));
    }
    EXPECT_GT(plant.qd().norm(), 0.5);  // it actually moved
    return worst / std::abs(e0);
  };
  const double coarse = drift(2e-4), fine = drift(2e-5);
  EXPECT_LT(fine, 0.2 * coarse);
  EXPECT_LT(fine, 5e-4);
}

TEST(Plant, PushIsForcePlusMomentAndGroundTruthIsMinusJtF) {
  const RobotDescription d = desc();
  Plant plant(d, PlantOptions{});
  Vec7 q;
  q << 0.1, 0.5, 0.2, -1.4, 0.3, 1.0, 0.0;
  const Vec3 F(10, -20, 5), point(0.02, 0.05, 0.0);
  for (int link : {3, 5, 7}) {
    plant.reset(q, Vec7::Zero());
    plant.set_pushes({});
    plant.step(static_gravity_torque(d, q));
    const Vec7 qdd0 = plant.qdd();
    plant.reset(q, Vec7::Zero());
    Push p;
    p.link = link;
    p.point = point;
    p.force = F;
    p.t_start = -1;
    p.t_end = 1;
    p.ramp = 0.001;
    plant.set_pushes({p});
    const Mat67 J = plant.point_jacobian(link, point);  // at the state the push acts on
    plant.step(static_gravity_torque(d, q));
    EXPECT_LT((plant.tau_ext_pushes() + J.topRows<3>().transpose() * F).norm(), 1e-12);
    for (int j = link; j < 7; ++j) EXPECT_EQ(plant.tau_ext_pushes()[j], 0.0);
    // M (qdd - qdd0) = -tau_ext
    const Vec7 expected = independent(d, q).M.ldlt().solve(Vec7(-plant.tau_ext_pushes()));
    EXPECT_LT((plant.qdd() - qdd0 - expected).norm(), 1e-6 * expected.norm()) << "link " << link;
  }
}

TEST(Plant, PushRampIsSmoothAndBounded) {
  Push p;
  p.t_start = 1.0;
  p.t_end = 3.0;
  p.ramp = 0.5;
  EXPECT_EQ(p.scale(0.99), 0.0);
  EXPECT_NEAR(p.scale(1.25), 0.5, 1e-12);
  EXPECT_EQ(p.scale(2.0), 1.0);
  EXPECT_NEAR(p.scale(2.75), 0.5, 1e-12);
  EXPECT_EQ(p.scale(3.01), 0.0);
}

// Press the tool on the platform with a known force and read the sensor.
struct PressResult {
  Vec3 measured;
  double penetration;
};
PressResult press(double K, double C, const Vec3& f_robot, double seconds) {
  const RobotDescription d = desc();
  Vec7 q;
  q << 0, M_PI / 6, 0, -M_PI / 2, 0, M_PI / 3, 0;
  PlantOptions o;
  o.platform.enabled = true;
  o.platform.stiffness = K;
  o.platform.damping = C;
  const auto t = dh_forward(d, q);
  const Vec3 tip = t[7].block<3, 3>(0, 0) * d.tool_tip_in_flange + t[7].block<3, 1>(0, 3);
  o.platform.top_center = tip + Vec3(0, 0, -0.001);
  Plant plant(d, o);
  plant.reset(q, Vec7::Zero());
  Vec7 damping;
  damping << 3, 3, 2, 2, 0.3, 0.1, 0.02;
  Measurement m;
  for (int k = 0; k < static_cast<int>(seconds / o.dt); ++k) {
    const Vec7 qq = plant.q();
    const Mat67 J = plant.point_jacobian(7, d.tool_tip_in_flange);
    // The robot applies f_robot on the environment (f_f of eq. 40; z < 0 presses down).
    const Vec7 tau = static_gravity_torque(d, qq) + J.topRows<3>().transpose() * f_robot -
                     damping.cwiseProduct(plant.qd());
    plant.step(tau);
    m = plant.measure();
  }
  return {m.tip_force, plant.penetration()};
}

TEST(Platform, StaticForceIsStiffnessTimesPenetration) {
  for (double K : {2000.0, 5000.0, 20000.0}) {
    for (double F : {5.0, 20.0}) {
      const PressResult r = press(K, 50, Vec3(0, 0, -F), 3.0);
      EXPECT_NEAR(r.measured.z(), -F, 0.02 * F) << "K " << K << " F " << F;
      EXPECT_LT(r.measured.head<2>().norm(), 0.05 * F);
      EXPECT_NEAR(-r.measured.z(), K * r.penetration, 0.03 * F) << "K " << K << " F " << F;
    }
  }
}

TEST(Platform, TangentialForceHasTheSignOfTheForceOnTheEnvironment) {
  // Pressing down 20 N while pushing 3 N along +x and 2 N along -y: friction (0.5) holds
  // the tip, so at rest the sensor must read the whole applied vector, tangential part
  // included, as the force of the robot on the platform (the sign the controller's
  // J_f^T f_f and observer assume). A sign error on the friction impulses would flip x, y.
  const Vec3 f(3.0, -2.0, -20.0);
  const PressResult r = press(5000, 50, f, 3.0);
  EXPECT_NEAR(r.measured.x(), f.x(), 0.05 * std::abs(f.x()));
  EXPECT_NEAR(r.measured.y(), f.y(), 0.05 * std::abs(f.y()));
  EXPECT_NEAR(r.measured.z(), f.z(), 0.02 * std::abs(f.z()));
}

TEST(Sensor, QuantizationNoiseAndDelay) {
  const RobotDescription d = desc();
  PlantOptions o;
  o.sensor.encoder_counts_per_rev = 4096;
  o.sensor.delay_cycles = 1;
  Plant plant(d, o);
  Vec7 q;
  q << 0.1234, -0.4321, 0.5, -1.0, 0.2, 0.7, -0.3;
  plant.reset(q, Vec7::Zero());
  const Measurement m0 = plant.measure();
  const double res = 2 * M_PI / 4096;
  for (int i = 0; i < 7; ++i) {
    EXPECT_NEAR(m0.q[i], q[i], 0.5 * res + 1e-15);
    EXPECT_NEAR(std::remainder(m0.q[i], res), 0.0, 1e-12);
  }
  for (int k = 0; k < 100; ++k) plant.step(Vec7::Zero());  // falls under gravity
  const Measurement m1 = plant.measure();
  EXPECT_EQ(m1.q, m0.q);  // one cycle old: the reading taken before the steps
  const Measurement m2 = plant.measure();
  EXPECT_NE(m2.q, m1.q);
}

// delay_cycles = d: the k-th reading is the state of reading k - d (the first d readings
// repeat the start state).
TEST(Sensor, DelayOfSeveralCycles) {
  const RobotDescription d = desc();
  for (const int delay : {2, 3, kMaxSensorDelay}) {
    PlantOptions o;
    o.sensor.delay_cycles = delay;
    Plant plant(d, o);
    Plant exact(d, PlantOptions{});
    Vec7 q;
    q << 0.1, -0.4, 0.5, -1.0, 0.2, 0.7, -0.3;
    plant.reset(q, Vec7::Zero());
    exact.reset(q, Vec7::Zero());
    std::vector<Vec7> truth;
    for (int k = 0; k < 12; ++k) {
      truth.push_back(exact.measure().q);
      const Measurement m = plant.measure();
      EXPECT_EQ(m.q, truth[static_cast<std::size_t>(std::max(0, k - delay))]) << delay << " " << k;
      for (int s = 0; s < 10; ++s) {  // falls under gravity
        plant.step(Vec7::Zero());
        exact.step(Vec7::Zero());
      }
    }
  }
}

}  // namespace
}  // namespace lwrctl::sim
