#pragma once
// Shared by the equality test, the benchmark and the callgrind driver of bench/step:
// the firmware configuration of each paper case translated into the reference's
// configuration, seeded random states near the paper poses, and a seeded closed-loop
// sequence (the firmware on the model as the plant) whose states both controllers replay.
#include <Eigen/Dense>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "lwrctl/boards/replay.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/model_file/params_file.hpp"
#include "lwrctl/reference/controller.hpp"
#include "model_plant.hpp"

namespace lwrctl::bench {

namespace fw = lwrctl::firmware;
namespace ref = lwrctl::reference;
namespace mdl = lwrctl::model;

// model/lwr4.json, which the reference reads.
inline const std::string kParamsPath = lwrctl::model_file::default_params_path().string();

// One control-cycle input.
struct State {
  mdl::Vec7 q, qd;
  mdl::Vec3 f;
  double dt = 1e-3;
};

// The firmware's default configuration of a case, as used by every test and benchmark
// here (the defaults of firmware/include/lwrctl/firmware/controller.hpp), without the
// velocity plausibility check: the reference implements the paper's law, not the sensor
// layer, and the states fed here are random or wrap around (not successive samples).
// (One definition with the board runs: lwrctl/boards/replay.hpp.)
template <class Stack>
fw::Config<Stack> case_config() {
  return lwrctl::boards::replay_config<Stack>();
}

// The same law in the reference's terms: task list per level, Ott columns, gains, targets.
template <class Stack>
ref::Config reference_config(const fw::Config<Stack>& c) {
  ref::Config r;
  r.levels.resize(static_cast<std::size_t>(Stack::kMainLevels));
  for (std::size_t t = 0; t < c.tasks.size(); ++t) {
    const fw::TaskSpec& s = Stack::kTables.tasks[t];
    const fw::TaskConfig& tc = c.tasks[t];
    ref::Task task;
    task.kind = s.kind == fw::TaskKind::kPosition ? ref::TaskKind::kPosition
                : s.kind == fw::TaskKind::kForce  ? ref::TaskKind::kForce
                                                  : ref::TaskKind::kOrientation;
    task.point = s.point == fw::TaskPoint::kToolTip ? ref::TaskPoint::kToolTip : ref::TaskPoint::kWrist;
    for (int a = 0; a < 3; ++a)
      if ((s.axes >> a) & 1u) task.axes.push_back(a);
    task.kp = tc.gains.kp;
    task.kd = tc.gains.kd;
    task.kf_p = tc.gains.kf_p;
    task.kf_i = tc.gains.kf_i;
    task.kf_d = tc.gains.kf_d;
    task.integral_limit = tc.gains.force_integral_limit;
    task.x_d = tc.target.x_d;
    task.xd_d = tc.target.xd_d;
    task.xdd_d = tc.target.xdd_d;
    task.R_d = tc.target.R_d;
    task.f_d = tc.target.f_d;
    r.levels[s.level].tasks.push_back(task);
  }
  for (std::size_t i = 0; i < r.levels.size(); ++i)
    for (int j = 0; j < 7; ++j)
      if ((c.basis.ott_columns[i] >> j) & 1u) r.levels[i].ott_columns.push_back(j);
  r.q_d = c.null_space.q_d;
  r.K_null = c.null_space.stiffness;
  r.D_null = c.null_space.damping;
  r.loop_damping_bound = c.loop.shaping ? c.loop.damping_bound : std::numeric_limits<double>::infinity();
  r.loop_stiffness_bound = c.loop.shaping ? c.loop.stiffness_bound : std::numeric_limits<double>::infinity();
  r.K_obs = c.observer.gain;
  r.trapezoid = c.observer.discretization == fw::ObserverDiscretization::kTrapezoid;
  r.held_torque = c.observer.torque_timing == fw::ObserverTorqueTiming::kHeld;
  r.compensation = c.observer.compensation;
  r.svd_rcond = c.basis.svd_rcond;
  r.dls_threshold = c.dls.threshold;
  r.dls_max_damping = c.dls.max_damping;
  r.torque_scale = c.safety.torque_scale;
  for (int a = 0; a < 3; ++a) {
    const bool intentional =
        c.contact_force == fw::ContactForce::kFullVector ||
        (c.contact_force == fw::ContactForce::kForceTaskAxes && ((Stack::kForceAxes >> a) & 1u));
    r.contact_force_axes(a) = intentional ? 1.0 : 0.0;
  }
  return r;
}

// A random state near the case's paper pose q_d (section 5): joints within +-0.15 rad
// (and 0.1 rad inside the limits), velocities within +-0.5 rad/s, a tip force around
// the Case I set point -5 N z with lateral components.
template <class Stack>
State random_state(const fw::Config<Stack>& c, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const mdl::Params p = mdl::nominal_params();
  State s;
  for (int j = 0; j < 7; ++j) {
    const double q = c.null_space.q_d(j) + 0.15 * u(rng);
    s.q(j) = std::clamp(q, p.q_min(j) + 0.1, p.q_max(j) - 0.1);
    s.qd(j) = 0.5 * u(rng);
  }
  s.f = mdl::Vec3(2.0 * u(rng), 2.0 * u(rng), -5.0 + 3.0 * u(rng));
  return s;
}

// Closed loop on the model itself (tests/support/model_plant.hpp): the firmware controller
// drives eq. 1, M qdd + C qd + g = tau - tau_ext - J_f^T f_f, integrated with RK4 at 1 kHz
// (torque held over the cycle). Start 0.05 rad (seeded) away from the paper pose; a 20 N
// push on the origin of DH frame 3 (tau_ext = -J_c^T F at every RK4 stage) from 0.2 s to
// 0.6 s; for stacks with a force task, a platform at the start tip height, K_env = 5000 N/m,
// C_env = 50 N s/m (eq. 40-41). Returns `n` cycle inputs (the measured f is the
// environment force of that sample).
template <class Stack>
std::vector<State> closed_loop_states(int n, std::uint64_t seed) {
  const fw::Config<Stack> cfg = case_config<Stack>();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double dt = 1e-3;
  test::Plant plant;
  plant.q = cfg.null_space.q_d;
  for (int j = 0; j < 7; ++j) plant.q(j) += 0.05 * u(rng);
  if (Stack::kHasForceTask) plant.place_platform_at(cfg.null_space.q_d);
  plant.push = {mdl::Frame::kLink3, mdl::Vec3(0.0, 20.0, 0.0), 0.2, 0.6};

  fw::Controller<Stack> ctrl(plant.params);
  std::vector<State> states;
  if (ctrl.configure(cfg) != fw::Status::kOk) return states;
  if (ctrl.start(plant.q, plant.qd, plant.tip_force()) != fw::Status::kOk) return states;
  for (int k = 0; k < n; ++k) {
    const State s{plant.q, plant.qd, plant.tip_force(), dt};
    states.push_back(s);
    const mdl::Vec7 tau = ctrl.step({s.q, s.qd, s.f, s.dt}).tau;
    plant.time = k * dt;  // the push window in cycles, not in a sum of dt
    plant.step(tau, dt);
  }
  return states;
}

// Eigen dynamic <-> fixed helpers.
inline Eigen::VectorXd dyn(const mdl::Vec7& v) { return Eigen::VectorXd(v); }

// max_j |a_j - b_j| / max(1, max_j |b_j|): the agreement measure of bench/step.
inline double rel_diff(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

}  // namespace lwrctl::bench
