// Callgrind driver for bench/step/callgrind.sh: replays the 1000 closed-loop states of a
// case (the same as lwrctl_bench_step) through the firmware or the reference controller,
// with callgrind collection switched on only around each step() call and the counters
// dumped after each call, so every dump holds exactly one control cycle.
//   valgrind --tool=callgrind --collect-atstart=no --combine-dumps=yes
//            lwrctl_step_callgrind {firmware|reference} {1|2|3} [N]
// Outside valgrind the client requests are no-ops.
#include <valgrind/callgrind.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "step_cases.hpp"

namespace {

using namespace lwrctl::bench;

template <class Stack>
int run(bool firmware, int n, std::uint64_t seed, int case_no) {
  const std::vector<State> states = closed_loop_states<Stack>(n, seed);
  if (static_cast<int>(states.size()) != n) return 1;
  double checksum = 0.0;
  if (firmware) {
    fw::Controller<Stack> ctrl(mdl::nominal_params());
    if (ctrl.configure(case_config<Stack>()) != fw::Status::kOk) return 1;
    if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) return 1;
    for (const State& s : states) {
      const fw::Input in{s.q, s.qd, s.f, s.dt};
      CALLGRIND_TOGGLE_COLLECT;
      const auto& out = ctrl.step(in);
      CALLGRIND_TOGGLE_COLLECT;
      CALLGRIND_DUMP_STATS;
      checksum += out.tau.sum();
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
  std::printf("%s case %d: %d cycles, checksum %.12g\n", firmware ? "firmware" : "reference",
              case_no, n, checksum);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s {firmware|reference} {1|2|3} [N]\n", argv[0]);
    return 2;
  }
  const std::string which = argv[1];
  const int c = std::atoi(argv[2]);
  const int n = argc > 3 ? std::atoi(argv[3]) : 1000;
  if ((which != "firmware" && which != "reference") || n < 1) return 2;
  const bool firmware = which == "firmware";
  // Same seeds as lwrctl_bench_step.
  switch (c) {
    case 1: return run<fw::CaseI>(firmware, n, 21, 1);
    case 2: return run<fw::CaseII>(firmware, n, 22, 2);
    case 3: return run<fw::CaseIII>(firmware, n, 23, 3);
    default: return 2;
  }
}
