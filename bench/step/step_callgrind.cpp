// Callgrind driver for bench/step/callgrind.sh: replays the 1000 closed-loop states of a
// case (the same as lwrctl_bench_step) through the firmware or the reference controller,
// with callgrind collection switched on only around each step() call and the counters
// dumped after each call, so every dump holds exactly one control cycle.
//   valgrind --tool=callgrind --collect-atstart=no --combine-dumps=yes
//            lwrctl_step_callgrind {firmware|reference|collision|collision-event} {1|2|3} [N]
// (also collision-sensing: the pipeline with the plausibility check on; collision-window: the
// same with the velocity-window test, CollisionConfig::velocity_window 5;
// collision-window-derived: the same with its model term from velocity_window_model())
// collision: the firmware with the collision pipeline on (collision.hpp, its defaults:
// the states are free motion, so it detects nothing and only the detection observer,
// the classification and the commanded acceleration run); collision-event: the same
// with every level at 1e-9 N m and no margins, so that every cycle is a collision-class cycle and
// the isolation fit runs in each (its worst case per cycle; reaction "continue", so the torque path
// is the tasks'). sensing: the firmware with the plausibility check of q and qd on (sensing.hpp);
// estimator: the same with the velocity estimator on (SensorModel::estimator).
// Outside valgrind the client requests are no-ops.
#include <valgrind/callgrind.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "step_cases.hpp"

namespace {

using namespace lwrctl::bench;

enum class Mode {
  kFirmware,
  kReference,
  kCollision,
  kCollisionEvent,
  kSensing,
  kEstimator,
  kCollisionSensing,        // the pipeline and the plausibility check on
  kCollisionWindow,         // the same with the velocity-window test (collision.hpp, issue 19)
  kCollisionWindowDerived,  // the same with its model term derived (velocity_window_model())
};

template <class Stack>
int run(Mode mode, int n, std::uint64_t seed, int case_no) {
  const std::vector<State> states = closed_loop_states<Stack>(n, seed);
  if (static_cast<int>(states.size()) != n) return 1;
  double checksum = 0.0;
  long events = 0;
  const bool firmware = mode != Mode::kReference;
  if (firmware) {
    fw::Controller<Stack> ctrl(mdl::nominal_params());
    fw::Config<Stack> cfg = case_config<Stack>();
    // sensing: the plausibility check of q and qd on (sensing.hpp, the default of every
    // deployed configuration; the states are successive samples of a closed loop).
    const bool window = mode == Mode::kCollisionWindow || mode == Mode::kCollisionWindowDerived;
    if (mode == Mode::kSensing || mode == Mode::kEstimator || mode == Mode::kCollisionSensing ||
        window)
      cfg.sensing = fw::SensorModel{};
    cfg.sensing.estimator = mode == Mode::kEstimator;
    if (mode == Mode::kCollision || mode == Mode::kCollisionEvent ||
        mode == Mode::kCollisionSensing || window) {
      cfg.collision.enabled = true;
      if (window) cfg.collision.velocity_window = 5;
      if (mode == Mode::kCollisionWindowDerived)
        (void)fw::set_velocity_window_levels(cfg.collision, cfg.observer.gain, false, cfg.sensing,
                                             1e-3);
      cfg.collision.reaction = fw::CollisionReaction::kContinue;
      if (mode == Mode::kCollisionEvent) {
        cfg.collision.lower.setConstant(1e-9);
        cfg.collision.upper.setConstant(2e-9);
        cfg.collision.impact.setConstant(1e-9);
        cfg.collision.isolation_level.setConstant(1e-9);
        cfg.collision.startup_blanking = 0.0;
        cfg.collision.speed_margin.setZero();
        cfg.collision.inertia_error = 0.0;
      }
    }
    if (ctrl.configure(cfg) != fw::Status::kOk) return 1;
    if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) return 1;
    for (const State& s : states) {
      fw::Input in{s.q, s.qd, s.f, s.dt};
      // An event: the states are the model's own, so r is ~0; a speed reading off by
      // 1e-3 rad/s makes it a few 1e-3 N m, above the 1e-9 levels.
      if (mode == Mode::kCollisionEvent) in.qd.array() += 1e-3;
      CALLGRIND_TOGGLE_COLLECT;
      const auto& out = ctrl.step(in);
      CALLGRIND_TOGGLE_COLLECT;
      CALLGRIND_DUMP_STATS;
      checksum += out.tau.sum();
      events += out.collision.contact_class == fw::ContactClass::kCollision;
    }
  } else {
    const ref::Robot robot = ref::load_robot(kParamsPath);
    ref::Controller ctrl(robot, reference_config(case_config<Stack>()));
    ctrl.start(dyn(states[0].q), dyn(states[0].qd));
    for (const State& s : states) {
      const Eigen::VectorXd q = dyn(s.q), qd = dyn(s.qd);
      CALLGRIND_TOGGLE_COLLECT;
      const auto& out = ctrl.step(q, qd, s.f, s.dt);
      CALLGRIND_TOGGLE_COLLECT;
      CALLGRIND_DUMP_STATS;
      checksum += out.tau.sum();
    }
  }
  std::printf("%s case %d: %d cycles, %ld collision-class, checksum %.12g\n",
              firmware ? "firmware" : "reference", case_no, n, events, checksum);
  return mode == Mode::kCollisionEvent && events < n - 1 ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(
        stderr,
        "usage: %s {firmware|reference|collision|collision-event|sensing|estimator} {1|2|3} [N]\n",
        argv[0]);
    return 2;
  }
  const std::string which = argv[1];
  const int c = std::atoi(argv[2]);
  const int n = argc > 3 ? std::atoi(argv[3]) : 1000;
  Mode mode;
  if (which == "firmware")
    mode = Mode::kFirmware;
  else if (which == "reference")
    mode = Mode::kReference;
  else if (which == "collision")
    mode = Mode::kCollision;
  else if (which == "collision-event")
    mode = Mode::kCollisionEvent;
  else if (which == "sensing")
    mode = Mode::kSensing;
  else if (which == "estimator")
    mode = Mode::kEstimator;
  else if (which == "collision-sensing")
    mode = Mode::kCollisionSensing;
  else if (which == "collision-window")
    mode = Mode::kCollisionWindow;
  else if (which == "collision-window-derived")
    mode = Mode::kCollisionWindowDerived;
  else
    return 2;
  if (n < 1) return 2;
  // Same seeds as lwrctl_bench_step.
  switch (c) {
    case 1:
      return run<fw::CaseI>(mode, n, 21, 1);
    case 2:
      return run<fw::CaseII>(mode, n, 22, 2);
    case 3:
      return run<fw::CaseIII>(mode, n, 23, 3);
    default:
      return 2;
  }
}
