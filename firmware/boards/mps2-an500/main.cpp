// lwrctl board image for the Arm MPS2 AN500 (Cortex-M7 with FPv5-D16; QEMU mps2-an500),
// issue 11. Bare metal: vector table, reset handler (FPU on before any floating-point
// instruction, stack painted, .data copied, .bss zeroed, static constructors), then the
// fixed-input run of one paper case (LWRCTL_BOARD_CASE = 1, 2, 3; lwrctl/boards/replay.hpp)
// on its recorded inputs, printed over Arm semihosting (SYS_WRITE0), ending with
// SYS_EXIT. No heap, no newlib I/O: the only output is the semihosting call below.
//
// Cost per step(): SysTick on the processor clock around each step(); under
// `qemu-system-arm -icount shift=0` one instruction is one virtual nanosecond, so the
// instructions per tick are measured at run time with a loop of known length
// ("calibrate" line) and tests/boards/compare_runs.py turns ticks into instructions.
#include <cstdint>

#include "lwrctl/boards/replay.hpp"

#define LWRCTL_RECORDED_ATTR [[gnu::section(".lwrctl_recorded")]]
#if LWRCTL_BOARD_CASE == 1
#include "recorded_case1.hpp"
#elif LWRCTL_BOARD_CASE == 2
#include "recorded_case2.hpp"
#elif LWRCTL_BOARD_CASE == 3
#include "recorded_case3.hpp"
#elif LWRCTL_BOARD_CASE == 4
#include "recorded_collision.hpp"
#else
#error "LWRCTL_BOARD_CASE must be 1, 2, 3 or 4 (the collision run)"
#endif

namespace fw = lwrctl::firmware;
namespace rb = lwrctl::boards;

extern "C" {
// Linker script symbols (an500.ld).
extern std::uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _stack_bottom, _stack_top;
extern void (*__preinit_array_start[])();
extern void (*__preinit_array_end[])();
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();
[[noreturn]] void lwrctl_reset();
void lwrctl_board_main();
void lwrctl_fault();
}

namespace {

constexpr std::uint32_t kStackPaint = 0x5AA5C33Cu;

// ---- Arm semihosting (QEMU: -semihosting-config enable=on,target=native) ----
constexpr int kSysWrite0 = 0x04;
constexpr int kSysExit = 0x18;
constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;  // QEMU exits with 0
constexpr std::uint32_t kAdpStoppedRunTimeError = 0x20023;     // QEMU exits with 1

int semihost(int op, std::uintptr_t arg) {
  register int r0 asm("r0") = op;
  register std::uintptr_t r1 asm("r1") = arg;
  asm volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}
void write_line(const char* s) {
  char buf[704];
  std::size_t n = 0;
  while (s[n] != '\0' && n + 2 < sizeof(buf)) { buf[n] = s[n]; ++n; }
  buf[n++] = '\n';
  buf[n] = '\0';
  (void)semihost(kSysWrite0, reinterpret_cast<std::uintptr_t>(buf));
}
[[noreturn]] void exit_board(bool ok) {
  (void)semihost(kSysExit, ok ? kAdpStoppedApplicationExit : kAdpStoppedRunTimeError);
  for (;;) {}
}

// ---- SysTick on the processor clock, free running, 24 bits, counting down ----
volatile std::uint32_t& reg(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint32_t*>(a); }
constexpr std::uintptr_t kSystCsr = 0xE000E010, kSystRvr = 0xE000E014, kSystCvr = 0xE000E018;

struct SysTickCounter {
  SysTickCounter() {
    reg(kSystRvr) = 0x00FFFFFFu;
    reg(kSystCvr) = 0u;
    reg(kSystCsr) = 0x5u;  // ENABLE | CLKSOURCE (processor clock), no interrupt
  }
  std::uint32_t now() const { return reg(kSystCvr); }
  std::uint32_t elapsed(std::uint32_t a, std::uint32_t b) const { return (a - b) & 0x00FFFFFFu; }
};

struct SemihostingSink {
  void operator()(const char* line) const { write_line(line); }
};

// The controller: static storage, constructed by the static constructors (init_array).
#if LWRCTL_BOARD_CASE == 1
using Case = fw::CaseI;
constexpr const rb::RecordedInput* kInputs = rb::recorded::kCase1;
constexpr const char* kName = "I";
#elif LWRCTL_BOARD_CASE == 2
using Case = fw::CaseII;
constexpr const rb::RecordedInput* kInputs = rb::recorded::kCase2;
constexpr const char* kName = "II";
#elif LWRCTL_BOARD_CASE == 3
using Case = fw::CaseIII;
constexpr const rb::RecordedInput* kInputs = rb::recorded::kCase3;
constexpr const char* kName = "III";
#else
// The collision run (issues 19 and 23): Case III with the collision pipeline on, on the
// inputs recorded with it on (tests/boards/gen_inputs.cpp "collision").
using Case = fw::CaseIII;
constexpr const rb::RecordedInput* kInputs = rb::recorded::kCollision;
constexpr const char* kName = "C";
#endif
fw::Controller<Case> g_controller{lwrctl::model::nominal_params()};

// A loop of exactly 2 instructions per iteration (subs, bne), `n` iterations.
void spin(std::uint32_t n) {
  asm volatile(
      "1: subs %0, %0, #1\n"
      "   bne 1b\n"
      : "+r"(n)
      :
      : "cc");
}

#if LWRCTL_BOARD_CASE == 4
// Called once after every cycle, outside the counted region: its address marks the cycle
// boundaries in the division / square-root log of tests/boards/collision_cost.py.
extern "C" [[gnu::noinline, gnu::used]] void lwrctl_cycle_mark() { asm volatile("" ::: "memory"); }

// The collision run's per-cycle line ("x", replay.hpp), then the mark.
struct CollisionHook {
  rb::CollisionLines<SemihostingSink> lines;
  void started() const noexcept { lwrctl_cycle_mark(); }  // configure() and start() apart
  template <class Out>
  void operator()(int k, const Out& out) const noexcept {
    lines(k, out);
    lwrctl_cycle_mark();
  }
};
#endif

std::uint32_t stack_used_bytes() {
  const std::uint32_t* p = &_stack_bottom;
  while (p < &_stack_top && *p == kStackPaint) ++p;
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(&_stack_top) -
                                    reinterpret_cast<std::uintptr_t>(p));
}

}  // namespace

// ---- Reset: FPU first, then the C++ run-time set-up, then main ----
extern "C" [[gnu::naked, noreturn]] void lwrctl_reset() {
  asm volatile(
      // CPACR (0xE000ED88): CP10 and CP11 full access, before any floating-point
      // instruction (the C++ code below is compiled with -mfloat-abi=hard).
      "ldr r0, =0xE000ED88\n"
      "ldr r1, [r0]\n"
      "orr r1, r1, #(0xF << 20)\n"
      "str r1, [r0]\n"
      "dsb\n"
      "isb\n"
      // Paint the whole stack (nothing is on it yet) for the high-water mark.
      "ldr r0, =_stack_bottom\n"
      "ldr r1, =_stack_top\n"
      "ldr r2, =0x5AA5C33C\n"
      "1: cmp r0, r1\n"
      "bhs 2f\n"
      "str r2, [r0], #4\n"
      "b 1b\n"
      // Copy .data from its load address, zero .bss.
      "2: ldr r0, =_sdata\n"
      "ldr r1, =_edata\n"
      "ldr r2, =_sidata\n"
      "3: cmp r0, r1\n"
      "bhs 4f\n"
      "ldr r3, [r2], #4\n"
      "str r3, [r0], #4\n"
      "b 3b\n"
      "4: ldr r0, =_sbss\n"
      "ldr r1, =_ebss\n"
      "movs r2, #0\n"
      "5: cmp r0, r1\n"
      "bhs 6f\n"
      "str r2, [r0], #4\n"
      "b 5b\n"
      "6: bl lwrctl_board_main\n"
      "7: b 7b\n"
      ".ltorg\n");
}

// Static objects with destructors (the controller) register them at construction; the
// board never returns from main, so they are never run: no exit-time table (newlib's would
// pull in more of the C library), and the DSO handle the registration names.
extern "C" {
void* __dso_handle = nullptr;
int __aeabi_atexit(void*, void (*)(void*), void*) { return 0; }
}

extern "C" void lwrctl_fault() {
  write_line("fault: exception taken (HardFault, MemManage, BusFault, UsageFault or NMI)");
  exit_board(false);
}

// Vector table: initial SP, reset, the system exceptions (all faults report and exit), and
// the 32 external interrupts of the AN500 (none enabled).
using Vector = void (*)();
[[gnu::section(".isr_vector"), gnu::used]] const Vector lwrctl_vectors[16 + 32] = {
    reinterpret_cast<Vector>(&_stack_top), lwrctl_reset, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault, lwrctl_fault, nullptr, nullptr, nullptr, nullptr,
    lwrctl_fault, lwrctl_fault, nullptr, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault, lwrctl_fault,
    lwrctl_fault, lwrctl_fault};

extern "C" void lwrctl_board_main() {
  for (auto* f = __preinit_array_start; f != __preinit_array_end; ++f) (*f)();
  for (auto* f = __init_array_start; f != __init_array_end; ++f) (*f)();

  SemihostingSink sink;
  SysTickCounter counter;
  rb::Line line;
  line.text("board mps2-an500 cortex-m7 fpv5-d16 lwrctl case ");
  line.text(kName);
  sink(line.c_str());

  // Instructions per SysTick tick: 2 * n instructions of spin() plus the call.
  constexpr std::uint32_t kSpin = 1000000u;
  const std::uint32_t t0 = counter.now();
  spin(kSpin);
  const std::uint32_t t1 = counter.now();
  line.clear();
  line.text("calibrate insns ");
  line.dec(2u * kSpin);
  line.text(" ticks ");
  line.dec(counter.elapsed(t0, t1));
  sink(line.c_str());

#if LWRCTL_BOARD_CASE == 4
  fw::Config<Case> cfg = rb::collision_replay_config<Case>();
#ifdef LWRCTL_BOARD_FIT_STATIONS
  cfg.collision.isolation_stations_per_cycle = LWRCTL_BOARD_FIT_STATIONS;  // a measurement
#endif
  const rb::ReplaySummary s = rb::replay(g_controller, kInputs, rb::kReplayCycles, kName, sink,
                                         counter, cfg, CollisionHook{{sink}});
#else
  const rb::ReplaySummary s =
      rb::replay(g_controller, kInputs, rb::kReplayCycles, kName, sink, counter);
#endif

  line.clear();
  line.text("stack used ");
  line.dec(stack_used_bytes());
  line.text(" of ");
  line.dec(static_cast<std::uint64_t>(reinterpret_cast<std::uintptr_t>(&_stack_top) -
                                      reinterpret_cast<std::uintptr_t>(&_stack_bottom)));
  sink(line.c_str());
  line.clear();
  line.text("ticks sum ");
  line.dec(s.ticks_sum);
  line.text(" min ");
  line.dec(s.ok ? s.ticks_min : 0u);
  line.text(" max ");
  line.dec(s.ticks_max);
  sink(line.c_str());
  sink(s.ok ? "end ok" : "end error");
  exit_board(s.ok);
}
