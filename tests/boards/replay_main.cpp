// The fixed-input run (lwrctl/boards/replay.hpp) on a hosted system: the host build and
// the aarch64 Linux board (under qemu-user) run this program; the Cortex-M7 image runs
// the same replay() on the same recorded inputs (firmware/boards/mps2-an500/main.cpp).
// tests/boards/compare_runs.py compares the outputs.
//   lwrctl_board_replay [CASE]       (CASE = 1, 2 or 3; default all three in turn;
//                                     4: the collision run, "case C", not in the default)
#include <cstdio>
#include <cstdlib>

#include "lwrctl/boards/replay.hpp"
#include "recorded_case1.hpp"
#include "recorded_case2.hpp"
#include "recorded_case3.hpp"
#include "recorded_collision.hpp"

namespace {

namespace fw = lwrctl::firmware;
namespace rb = lwrctl::boards;

struct StdoutSink {
  void operator()(const char* line) const { std::printf("%s\n", line); }
};
struct NoCounter {  // the host's cost figures come from callgrind (bench/step)
  std::uint32_t now() const { return 0; }
  std::uint32_t elapsed(std::uint32_t, std::uint32_t) const { return 0; }
};

template <class Stack>
bool run(const rb::RecordedInput* in, const char* name) {
  static fw::Controller<Stack> ctrl{lwrctl::model::nominal_params()};
  StdoutSink sink;
  NoCounter counter;
  return rb::replay(ctrl, in, rb::kReplayCycles, name, sink, counter).ok;
}

// The collision run (the Cortex-M7 collision image's, main.cpp with LWRCTL_BOARD_CASE 4).
bool run_collision() {
  static fw::Controller<fw::CaseIII> ctrl{lwrctl::model::nominal_params()};
  StdoutSink sink;
  NoCounter counter;
  return rb::replay(ctrl, rb::recorded::kCollision, rb::kReplayCycles, "C", sink, counter,
                    rb::collision_replay_config<fw::CaseIII>(),
                    rb::CollisionLines<StdoutSink>{sink})
      .ok;
}

}  // namespace

int main(int argc, char** argv) {
  const int only = argc > 1 ? std::atoi(argv[1]) : 0;
  bool ok = true;
  if (only == 0 || only == 1) ok = run<fw::CaseI>(rb::recorded::kCase1, "I") && ok;
  if (only == 0 || only == 2) ok = run<fw::CaseII>(rb::recorded::kCase2, "II") && ok;
  if (only == 0 || only == 3) ok = run<fw::CaseIII>(rb::recorded::kCase3, "III") && ok;
  if (only == 4) ok = run_collision() && ok;
  std::printf("end %s\n", ok ? "ok" : "error");
  return ok ? 0 : 1;
}
