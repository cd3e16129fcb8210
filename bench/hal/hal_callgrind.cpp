// Callgrind driver for bench/hal/callgrind.sh: replays the 1000 recorded cycles of
// lwrctl_bench_hal (hal_replay.hpp) through the JointDrives facade and the firmware's
// Controller<CaseIII>, with callgrind collection switched on only around the selected
// part of each cycle and the counters dumped after each cycle, so every dump holds
// exactly one cycle of that part:
//   read    JointDrives::read() of the cycle's frames
//   write   JointDrives::write(): 7 RPDOs + SYNC
//   step    Controller::step() inside the cycle
//   cycle   read + conversion + step + conversion + write
//   alone   step() alone on the same decoded inputs, no HAL work between the calls
//   valgrind --tool=callgrind --collect-atstart=no --combine-dumps=yes
//            lwrctl_hal_callgrind {read|write|step|cycle|alone} [N [I|II|III]]
// (N <= 1000; the controller stack, default Case III: the hal's frames are the same, the
// step() they are compared with is that case's, on its own closed-loop states).
// Outside valgrind the client requests are no-ops.
#include <valgrind/callgrind.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>

#include "hal_replay.hpp"

namespace {

using namespace lwrctl::bench;
using namespace lwrctl::bench::hal_cycle;

enum class Part { kRead, kWrite, kStep, kCycle, kAlone };

template <class Stack>
int run(Part part, std::size_t n) {
  const std::vector<State> states = closed_loop_states<Stack>(kStates, kStatesSeed);
  static Replay replay;  // large: not on the stack
  std::string why;
  if (!replay.setup(states, why)) {
    std::fprintf(stderr, "HAL replay set-up failed: %s\n", why.c_str());
    return 1;
  }
  fw::Controller<Stack> ctrl(mdl::nominal_params());
  if (ctrl.configure(case_config<Stack>()) != fw::Status::kOk) return 1;
  if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) return 1;
  double checksum = 0.0;
  bool ok = true;
  if (part == Part::kAlone) {
    // The same inputs as the cycle, decoded in a pass without collection.
    std::vector<fw::Input> inputs;
    for (std::size_t k = 0; k < n; ++k) {
      replay.fill(k);
      ok = ok && replay.read() == hal::Status::kOk && replay.cycle_ok();
      inputs.push_back(controller_input(replay.feedback(), states[k % states.size()]));
      ok = ok && replay.write(torque_array(mdl::Vec7::Zero())) == hal::Status::kOk;
    }
    for (const fw::Input& in : inputs) {
      CALLGRIND_TOGGLE_COLLECT;
      const auto& out = ctrl.step(in);
      CALLGRIND_TOGGLE_COLLECT;
      CALLGRIND_DUMP_STATS;
      checksum += out.tau.sum();
    }
  } else {
    for (std::size_t k = 0; k < n; ++k) {
      replay.fill(k);
      if (part == Part::kRead || part == Part::kCycle) CALLGRIND_TOGGLE_COLLECT;
      const hal::Status rs = replay.read();
      if (part == Part::kRead) CALLGRIND_TOGGLE_COLLECT;
      const fw::Input in = controller_input(replay.feedback(), states[k % states.size()]);
      if (part == Part::kStep) CALLGRIND_TOGGLE_COLLECT;
      const auto& out = ctrl.step(in);
      if (part == Part::kStep) CALLGRIND_TOGGLE_COLLECT;
      const std::array<double, hal::kJointCount> tau = torque_array(out.tau);
      if (part == Part::kWrite) CALLGRIND_TOGGLE_COLLECT;
      const hal::Status ws = replay.write(tau);
      if (part == Part::kWrite || part == Part::kCycle) CALLGRIND_TOGGLE_COLLECT;
      CALLGRIND_DUMP_STATS;
      ok = ok && rs == hal::Status::kOk && ws == hal::Status::kOk && replay.cycle_ok();
      checksum += out.tau.sum();
    }
  }
  if (!ok) {
    std::fprintf(stderr, "a replayed cycle failed (not kOk, stale feedback or left kActive)\n");
    return 1;
  }
  std::printf("%zu cycles, torque checksum %.12g\n", n, checksum);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s {read|write|step|cycle|alone} [N [I|II|III]]\n", argv[0]);
    return 2;
  }
  const std::string which = argv[1];
  const int n = argc > 2 ? std::atoi(argv[2]) : kStates;
  if (n < 1 || n > kStates) return 2;  // one pass over the recording, no wrap-around
  const std::string stack = argc > 3 ? argv[3] : "III";
  const std::pair<const char*, Part> parts[] = {
      {"read", Part::kRead},   {"write", Part::kWrite}, {"step", Part::kStep},
      {"cycle", Part::kCycle}, {"alone", Part::kAlone},
  };
  for (const auto& [name, part] : parts) {
    if (which != name) continue;
    const auto count = static_cast<std::size_t>(n);
    if (stack == "I") return run<fw::CaseI>(part, count);
    if (stack == "II") return run<fw::CaseII>(part, count);
    if (stack == "III") return run<fw::CaseIII>(part, count);
    return 2;
  }
  return 2;
}
