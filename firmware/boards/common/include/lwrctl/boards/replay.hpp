#pragma once
// The fixed-input run of the control boards (issue 11), shared by every place that runs
// it: the Cortex-M7 image (firmware/boards/mps2-an500), the host and aarch64 replay
// program (tests/boards/replay_main.cpp) and the benchmark states of bench/step.
//
// A recorded input sequence (one closed-loop run of the firmware on the model plant,
// generated on the host by tests/boards/gen_inputs.cpp, built into the image as constant
// data) is replayed through Controller<Stack>: configure(replay_config), start() at the
// first sample, then one step() per sample. Every cycle writes one text line:
//
//   c <k> <ticks> <tau_1..7> <r_1..7> <mode> <status bits>
//
// with the doubles as the 16 hex digits of their IEEE-754 bit pattern (exact; the
// comparison script turns them back into doubles). <ticks> is the target's cycle-cost
// counter around step() (0 where there is none, e.g. on the host).
//
// Embedded rules: no heap, no exceptions, no I/O of its own (the caller's Sink writes the
// lines), fixed-size buffers.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "lwrctl/firmware/controller.hpp"

namespace lwrctl::boards {

// One recorded cycle input: the measured q, qd and tip force (dt is kReplayDt).
struct RecordedInput {
  double q[7];
  double qd[7];
  double f[3];
};

inline constexpr double kReplayDt = 1e-3;  // [s], the period of the recorded run
inline constexpr int kReplayCycles = 1000;  // samples per case (1 s at 1 kHz)

// Seeds of the recorded closed-loop runs per case (1, 2, 3): the states of bench/step too.
constexpr std::uint64_t replay_seed(int case_no) noexcept {
  return case_no == 1 ? 21u : case_no == 2 ? 22u : 23u;
}

// The configuration of the fixed-input runs and of bench/step (its case_config()): the
// firmware defaults without the velocity plausibility check (bench/step also feeds random,
// non-successive states to the reference, which implements the paper's law, not the
// sensor layer).
template <class Stack>
firmware::Config<Stack> replay_config() noexcept {
  firmware::Config<Stack> c = firmware::default_config<Stack>();
  c.sensing.plausibility = false;
  return c;
}

// The collision run of the Cortex-M7 image (issues 19 and 23): the same configuration
// with the collision pipeline on (collision.hpp defaults: detection, isolation by the
// fit, reflex reaction), on inputs recorded with it on (gen_inputs.cpp "collision").
template <class Stack>
firmware::Config<Stack> collision_replay_config() noexcept {
  firmware::Config<Stack> c = replay_config<Stack>();
  c.collision.enabled = true;
  return c;
}

// A fixed-size text line.
class Line {
 public:
  void clear() noexcept { n_ = 0; buf_[0] = '\0'; }
  void put(char c) noexcept {
    if (n_ + 1 < sizeof(buf_)) { buf_[n_++] = c; buf_[n_] = '\0'; }
  }
  void text(const char* s) noexcept { while (*s != '\0') put(*s++); }
  void dec(std::uint64_t v) noexcept {
    char tmp[24];
    std::size_t i = 0;
    do { tmp[i++] = static_cast<char>('0' + v % 10u); v /= 10u; } while (v != 0u);
    while (i > 0) put(tmp[--i]);
  }
  void hex(std::uint64_t v, int digits) noexcept {
    for (int d = digits - 1; d >= 0; --d) {
      const unsigned nib = static_cast<unsigned>((v >> (4 * d)) & 0xFu);
      put(static_cast<char>(nib < 10u ? '0' + nib : 'a' + (nib - 10u)));
    }
  }
  void bits(double x) noexcept {
    std::uint64_t u;
    std::memcpy(&u, &x, sizeof u);
    hex(u, 16);
  }
  [[nodiscard]] const char* c_str() const noexcept { return buf_; }
  [[nodiscard]] std::size_t size() const noexcept { return n_; }

 private:
  char buf_[640] = {};
  std::size_t n_ = 0;
};

// Summary of one run, for the board's own report lines.
struct ReplaySummary {
  int cycles = 0;
  std::uint64_t ticks_sum = 0, ticks_min = ~std::uint64_t{0}, ticks_max = 0;
  bool ok = false;
};

// After each cycle's line, outside the counted region: nothing (the paper cases' runs).
struct NoCycleHook {
  template <class Out>
  void operator()(int, const Out&) const noexcept {}
};

// The collision run's extra line per cycle (after the cycle's "c" line):
//   x <k> <class> <fitted> <link> <reacting>
// class 0 none, 1 contact, 2 collision (CollisionReport); in a cycle of class 1 or 2 the
// isolation fit ran (its stations of the cycle), so these are the event cycles.
template <class Sink>
struct CollisionLines {
  Sink& sink;
  template <class Out>
  void operator()(int k, const Out& out) const noexcept {
    Line line;
    line.text("x ");
    line.dec(static_cast<std::uint64_t>(k));
    line.put(' ');
    line.dec(static_cast<std::uint64_t>(out.collision.contact_class));
    line.text(out.collision.fitted ? " 1 " : " 0 ");
    line.dec(out.collision.link);
    line.text(out.collision.reacting ? " 1" : " 0");
    sink(line.c_str());
  }
};

// Replays `n` recorded inputs through `ctrl`. Sink: `void operator()(const char* line)`
// (one line, no newline). Counter: `std::uint32_t now()`, `std::uint32_t elapsed(a, b)`.
// `cfg`: the configuration (replay_config() by default); `hook(k, output)` runs after
// cycle k's line, and `hook.started()` (if the hook has it) after configure() and start().
template <class Stack, class Sink, class Counter, class Hook = NoCycleHook>
ReplaySummary replay(firmware::Controller<Stack>& ctrl, const RecordedInput* in, int n,
                     const char* name, Sink& sink, Counter& counter,
                     const firmware::Config<Stack>& cfg = replay_config<Stack>(),
                     Hook hook = {}) noexcept {
  ReplaySummary s;
  Line line;
  line.text("case ");
  line.text(name);
  line.text(" cycles ");
  line.dec(static_cast<std::uint64_t>(n));
  sink(line.c_str());
  if (n < 1) return s;
  firmware::Input first;
  for (int j = 0; j < 7; ++j) { first.q(j) = in[0].q[j]; first.qd(j) = in[0].qd[j]; }
  for (int a = 0; a < 3; ++a) first.f_tip(a) = in[0].f[a];
  {
    const auto a = ctrl.configure(cfg);
    const auto b = a == firmware::Status::kOk ? ctrl.start(first.q, first.qd, first.f_tip) : a;
    if (b != firmware::Status::kOk) {
      Line l2;  // which call refused, and why
      l2.text(a == firmware::Status::kOk ? "error start " : "error configure ");
      l2.text(firmware::status_name(b));
      sink(l2.c_str());
      return s;
    }
  }
  if constexpr (requires { hook.started(); }) hook.started();  // configure() and start() done
  for (int k = 0; k < n; ++k) {
    firmware::Input x;
    for (int j = 0; j < 7; ++j) { x.q(j) = in[k].q[j]; x.qd(j) = in[k].qd[j]; }
    for (int a = 0; a < 3; ++a) x.f_tip(a) = in[k].f[a];
    x.dt = kReplayDt;
    const std::uint32_t t0 = counter.now();
    const firmware::Output<Stack>& out = ctrl.step(x);
    const std::uint32_t t1 = counter.now();
    const std::uint32_t ticks = counter.elapsed(t0, t1);
    s.ticks_sum += ticks;
    if (ticks < s.ticks_min) s.ticks_min = ticks;
    if (ticks > s.ticks_max) s.ticks_max = ticks;
    line.clear();
    line.text("c ");
    line.dec(static_cast<std::uint64_t>(k));
    line.put(' ');
    line.dec(ticks);
    for (int j = 0; j < 7; ++j) { line.put(' '); line.bits(out.tau(j)); }
    for (int j = 0; j < 7; ++j) { line.put(' '); line.bits(out.residual(j)); }
    line.put(' ');
    line.dec(static_cast<std::uint64_t>(out.mode));
    line.put(' ');
    line.hex(out.status.bits, 8);
    sink(line.c_str());
    hook(k, out);
  }
  s.cycles = n;
  s.ok = true;
  return s;
}

}  // namespace lwrctl::boards
