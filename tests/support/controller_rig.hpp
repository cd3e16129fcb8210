#pragma once
// A controller of one task stack on the model plant (model_plant.hpp), started at the
// paper pose q_d of its default configuration: the fixture of the closed-loop, observer
// and safety tests. Change `cfg` (and the plant) before start(); then cycle() measures
// the plant, runs one step() and integrates the plant over one period with its torque.
// GoogleTest assertions: call start() from a test body (ASSERT_* returns from start()).
#include <gtest/gtest.h>

#include "lwrctl/firmware/controller.hpp"
#include "model_plant.hpp"

namespace lwrctl::test {

template <class Stack>
struct Rig {
  static constexpr double kDt = 1e-3;  // control period [s]

  Plant plant;
  firmware::Controller<Stack> ctrl{model::nominal_params()};
  firmware::Config<Stack> cfg = firmware::default_config<Stack>();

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
