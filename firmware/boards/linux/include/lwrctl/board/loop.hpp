#pragma once
// The controller's cycle on the bus, as a library function: bring-up (configure,
// activate), one cycle per period on an absolute-deadline schedule (read the TPDOs,
// step, write the RPDOs and the SYNC), the end of the run (board::end_run_on_bus). The
// port(s), the clock and the controller are injected: the board program passes SocketCAN
// ports and the Linux clock (linux_clock.hpp); the tests pass the in-process bus with the
// emulated drives and a clock whose time is an input, so a run is deterministic.
#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "lwrctl/hal/joint_drives.hpp"

namespace lwrctl::board {

// Exit codes of the board program and lwrctl-ctrl (docs/vcan.md, --help).
inline constexpr int kExitOk = 0;
inline constexpr int kExitInternal = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kExitConfig =
    3;  // a bad scenario / configuration file, or the controller refused it
inline constexpr int kExitOutput = 4;
inline constexpr int kExitBus = 7;          // drive fault, lost node, interface error, refused SDO
inline constexpr int kExitFault = 8;        // the controller latched a fault (stale data)
inline constexpr int kExitInterrupted = 9;  // SIGINT / SIGTERM
inline constexpr int kExitStartTimeout = 10;      // the drives did not come up in time
inline constexpr int kExitCommInsufficient = 11;  // --communication-test: below 90 % in time
inline constexpr int kExitNotRealtime = 12;       // --require-rt on a kernel without PREEMPT_RT
inline constexpr int kExitBitrateSet = 13;  // --set-bitrates: the kernel refused (bitrates.hpp)
inline constexpr int kExitBitrateMismatch = 14;  // an interface's bit rates differ from the file

// Time and waiting, the program's (only programs own clocks). Bus time in ns from the
// start of the run.
struct LoopClock {
  virtual ~LoopClock() = default;
  [[nodiscard]] virtual std::uint64_t now_ns() = 0;
  // Sleeps until bus time t_ns (returns early when a stop is requested).
  virtual void sleep_until(std::uint64_t t_ns) = 0;
  // Waits until a frame may be pending on a port, or bus time until_ns; false on timeout.
  virtual bool wait_frames(std::uint64_t until_ns) = 0;
  // SIGINT / SIGTERM (or the test's request).
  [[nodiscard]] virtual bool stop_requested() = 0;
};

struct CycleReply {
  std::array<double, hal::kJointCount> tau{};
  int mode = 0;        // firmware::Mode as a number (recorded)
  bool fault = false;  // the controller latched a fault: the run ends (kExitFault)
};

// The controller behind the loop (the firmware's Controller<Stack>, or zero torque for
// the communication test).
class CycleController {
 public:
  virtual ~CycleController() = default;
  // At the first feedback with every drive enabled: configure / start. False ends the
  // run with kExitConfig and `why` saying what was refused.
  [[nodiscard]] virtual bool start(const hal::JointFeedback& first, double dt,
                                   std::string& why) = 0;
  [[nodiscard]] virtual const CycleReply& cycle(const hal::JointFeedback& fb, double dt) = 0;
};

// The zero-torque controller of the communication test.
class ZeroTorque final : public CycleController {
 public:
  [[nodiscard]] bool start(const hal::JointFeedback&, double, std::string&) override {
    return true;
  }
  [[nodiscard]] const CycleReply& cycle(const hal::JointFeedback&, double) override { return r_; }

 private:
  CycleReply r_{};
};

// What a node must report before the facade configures it (from its CiA 306 EDS file,
// config_file.hpp): 0x1000 device type, 0x1018:01 vendor-ID, :02 product code, :03
// revision number (CiA 301 §7.5.2.1, §7.5.2.29), read by SDO.
struct NodeIdentity {
  std::uint8_t node = 0, bus = 0;
  std::string who;     // "joint 3", "force sensor"
  std::string source;  // the EDS file, for the message
  std::uint32_t device_type = 0, vendor = 0, product = 0, revision = 0;
  // Joint index or hal::kSensorSlot: the node's own SDO timeout, if the facade has one.
  std::size_t slot = 0;
};

// Reads the four objects of `id` on ports[id.bus] (one SDO upload after another, polling
// every millisecond of `clock`, each within timeout_ns). False with `why` naming the
// object, the value read and the value the EDS says, or the abort / timeout.
bool check_identity(std::span<hal::can::Port* const> ports, LoopClock& clock,
                    const NodeIdentity& id, std::uint64_t timeout_ns, std::string& why);

struct LoopOptions {
  long steps = 0;                        // cycles after bring-up
  double dt = 1e-3;                      // the controller's time step [s]
  std::uint64_t period_ns = 1'000'000;   // wall-clock period (the SYNC period)
  std::uint64_t feedback_window_ns = 0;  // after the wake-up, wait this long for missing TPDOs
  double startup_timeout_s = 20.0;
  bool record = true;  // keep one CycleRecord per cycle (preallocated for `steps`)
  // Called once every drive is enabled, before the controller starts (the programs print
  // "running": the VM test waits for it).
  std::function<void(long startup_cycles)> on_running;
  // Checked before the facade's configuration (bus file `eds` keys); a mismatch ends the
  // run with kExitBus before anything is written to a node.
  std::vector<NodeIdentity> identity;
  std::uint64_t sdo_timeout_ns = 50'000'000;
};

struct CycleRecord {
  double t;
  std::array<double, hal::kJointCount> q, tau;
  int mode;
  unsigned fresh;
  bool force_fresh;
  double late_us, step_us;
  double feedback_us;  // from the wake-up to the last expected TPDO (-1: not all arrived)
};

struct LoopResult {
  int rc = kExitOk;
  std::string why;  // non-empty when rc != 0
  long startup_cycles = 0;
  long cycles = 0;           // cycles run
  long late_cycles = 0;      // woke more than half a period after the deadline
  long late_frames = 0;      // cycles whose feedback missed a joint's or the sensor's TPDOs
  long lost_feedback = 0;    // (cycle, joint or sensor) pairs without feedback in time
  long skipped_periods = 0;  // wall-clock periods dropped after overruns
  std::vector<double> late_us, step_us, feedback_us;
  std::vector<CycleRecord> rows;
  bool drives_disabled = false;
  hal::FacadeCounters counters{};  // at the end of the run
  // EMCY per node (index = node-ID 1-8): how many, the last error code.
  std::array<std::uint32_t, 9> emcy_count{};
  std::array<std::uint16_t, 9> emcy_last{};
};

// Bring-up, `steps` cycles, end of run on every port. jd: initialised (JointDrives::init
// on `ports`), not configured.
LoopResult run_loop(hal::JointDrives& jd, std::span<hal::can::Port* const> ports, LoopClock& clock,
                    CycleController& ctl, const LoopOptions& o);

// The q-th quantile (nearest rank) of v; 0 for an empty v.
double quantile(std::vector<double> v, double q);

// --communication-test (as libfranka's communication_test): the share of cycles whose
// feedback (every joint's and the sensor's TPDOs) arrived in time, and its verdict:
// below 95 % a warning, below 90 % insufficient for control.
enum class CommVerdict { kOk, kWarning, kInsufficient };
struct CommReport {
  long cycles = 0, in_time = 0, lost_feedback = 0;
  double share = 0;  // in_time / cycles
  double late_p50_us = 0, late_p99_us = 0, late_max_us = 0;
  double feedback_p50_us = 0, feedback_p99_us = 0, feedback_max_us = 0;  // among the in-time cycles
  CommVerdict verdict = CommVerdict::kInsufficient;
};
inline constexpr double kCommWarningShare = 0.95;
inline constexpr double kCommInsufficientShare = 0.90;
CommReport communication_report(const LoopResult& r);
const char* verdict_name(CommVerdict v);

// The kernel's real-time capability (libfranka checks this first, too): PREEMPT_RT when
// /sys/kernel/realtime reads 1 or `uname -v` names PREEMPT_RT; "preempt" for a
// preemptible (PREEMPT, PREEMPT_DYNAMIC) kernel without RT; else none. Inputs as text,
// so the decision is testable; linux_clock.hpp reads them.
enum class KernelRt { kPreemptRt, kPreempt, kNone };
KernelRt classify_kernel(const std::string& sys_kernel_realtime, const std::string& uname_version);
const char* kernel_rt_name(KernelRt k);

}  // namespace lwrctl::board
