#pragma once
// A controller of one task stack on the model plant (model_plant.hpp), started at the
// paper pose q_d of its default configuration: the fixture of the closed-loop, observer
// and safety tests. Change `cfg` (and the plant) before start(); then cycle() measures
// the plant, runs one step() and integrates the plant over one period with its torque.
// GoogleTest assertions: call start() from a test body (ASSERT_* returns from start()).
#include <gtest/gtest.h>

#include <algorithm>

#include "lwrctl/firmware/controller.hpp"
#include "model_plant.hpp"

namespace lwrctl::test {

// The stated sensor model of the model plant's exact measurements (sensing.hpp): no noise,
// no quantization, so the plausibility gates are as tight as they get (and every
// closed-loop test also checks that physical motion never trips them).
inline firmware::SensorModel exact_sensors() {
  firmware::SensorModel m;
  m.encoder_counts_per_rev = 0.0;
  m.q_noise = 0.0;
  m.qd_noise = 0.0;
  return m;
}
template <class Stack>
firmware::Config<Stack> exact_sensor_config() {
  firmware::Config<Stack> c = firmware::default_config<Stack>();
  c.sensing = exact_sensors();
  return c;
}

// The largest error of the motion tasks (position [m], orientation |eps|) of one output.
template <class Stack>
double max_task_error(const firmware::Output<Stack>& out) {
  double e = 0.0;
  for (std::size_t t = 0; t < out.task_error.size(); ++t)
    if (Stack::kTables.tasks[t].kind != firmware::TaskKind::kForce)
      e = std::max(e, out.task_error[t].cwiseAbs().maxCoeff());
  return e;
}

template <class Stack>
struct Rig {
  static constexpr double kDt = 1e-3;  // control period [s]

  Plant plant;
  firmware::Controller<Stack> ctrl{model::nominal_params()};
  firmware::Config<Stack> cfg = exact_sensor_config<Stack>();

  // Plant at rest at q_d, then configure() and start() (with the contact force there).
  void start() {
    plant.q = cfg.null_space.q_d;
    plant.qd.setZero();
    ASSERT_EQ(ctrl.configure(cfg), firmware::Status::kOk);
    ASSERT_EQ(ctrl.start(plant.q, plant.qd, plant.tip_force()), firmware::Status::kOk);
  }
  // The measurements of the current plant state.
  firmware::Input input() {
    firmware::Input in;
    in.q = plant.q;
    in.qd = plant.qd;
    in.f_tip = plant.tip_force();
    in.dt = kDt;
    return in;
  }
  const firmware::Output<Stack>& cycle() {
    const firmware::Output<Stack>& out = ctrl.step(input());
    plant.step(out.tau, kDt);
    return out;
  }
};

}  // namespace lwrctl::test
