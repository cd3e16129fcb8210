#pragma once
// The Linux side of the controller's program, shared by the board program (lwrctl-board,
// firmware/boards/linux/main.cpp) and lwrctl-ctrl (sim_host, the same run with the
// controller of a simulation scenario): the bus options of the command line, the kernel
// check, mlockall + SCHED_FIFO, the SocketCAN ports, the Linux clock (absolute deadlines,
// clock_nanosleep TIMER_ABSTIME; ppoll for the feedback window), run_loop, the outputs
// ctrl.csv and ctrl_summary.json. Linux program code: exceptions for bad options.
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "lwrctl/board/arm_bus.hpp"
#include "lwrctl/board/config_file.hpp"
#include "lwrctl/board/loop.hpp"

namespace lwrctl::board {

// The options both programs take (see their --help).
struct BusOptions {
  std::vector<std::string> ifaces;
  std::string layout = "two-fd", torque_object = "fine";
  int rt_priority = 80;
  bool require_rt = false;
  double startup_timeout = 20.0;
  std::optional<double> period_ms;      // wall-clock cycle; default dt
  double feedback_window_us = 0.0;      // wait this long after the wake-up for missing TPDOs
  double sdo_timeout_ms = 50.0;         // JointDrivesConfig::sdo_timeout_ns
  double heartbeat_timeout_ms = 100.0;  // JointDrivesConfig::heartbeat_timeout_ns
  // A bus file (config_file.hpp, apply_bus_file) sets the facade's configuration (node-IDs,
  // buses, scaling, torque object), the interfaces, the SYNC period and the timeouts.
  std::optional<hal::JointDrivesConfig> facade;
  std::string bus_file;
  ArmDrives arm{};                     // the bus file's drive data (with a bus file)
  std::vector<NodeIdentity> identity;  // the bus file's EDS identities, checked at start-up
  // The bus file's bit rates per interface and its `fd` (bitrates.hpp). With
  // check_bitrates (lwrctl-board) run_on_can reads each interface back before it opens
  // the buses and refuses a CAN interface that differs; set_bitrates (--set-bitrates) sets
  // them first. Without a bus file there is nothing to check.
  std::vector<BusBitrate> rates;
  bool fd = true;
  bool check_bitrates = false, set_bitrates = false;
  // Options given on the command line, so a bus file can refuse to be mixed with them.
  std::vector<std::string> given;
};

// An option ("--x") given twice in `args` is refused (std::invalid_argument naming it), not
// "the last one wins": lwrctl-board's and lwrctl-ctrl's command lines.
void refuse_repeated_options(const std::vector<std::string>& args);
// A number option in [lo, hi] (hi inclusive); std::invalid_argument naming the option.
double parse_number(const char* opt, const std::string& v, double lo, double hi, const char* unit);
// "vcan0,vcan2" -> {"vcan0", "vcan2"}; std::invalid_argument for an empty name.
std::vector<std::string> parse_can_list(const std::string& list);
// args[i] is one of the BusOptions options: consumes it (and its value), true; else false.
bool parse_bus_option(const std::vector<std::string>& args, std::size_t& i, BusOptions& o);
// The interface count against the layout; with a bus file, that neither --bus-layout nor
// --torque-object was given (the file's drive data say them). std::invalid_argument.
void check_bus_options(const BusOptions& o);
// The bus file `b` (read from o.bus_file) into o: facade configuration, interfaces, EDS
// identities, drive data. The options given on the command line that the file also says
// override the file's value: --can (as many interfaces as the file has buses: other names
// for the same buses, e.g. the test VM's vcan0,vcan2), --period-ms (the SYNC period),
// --sdo-timeout-ms, --heartbeat-timeout-ms. Then check_bus_options.
void apply_bus_file(BusOptions& o, const BusFile& b);
// The help text of the BusOptions options.
extern const char* const kBusOptionsHelp;

// What the kernel offers, from /sys/kernel/realtime and uname(2).
struct KernelInfo {
  KernelRt rt = KernelRt::kNone;
  std::string version;  // uname -v
  std::string machine;  // uname -m: the CPU the program runs on (aarch64 under qemu-user too)
};
KernelInfo read_kernel_info();

// mlockall + SCHED_FIFO at `priority` when permitted; what was granted, in words.
std::string realtime_setup(int priority);

// SIGINT / SIGTERM set the stop flag that the Linux clock reports.
void install_stop_signals();

// One run on SocketCAN: kernel check (kExitNotRealtime with --require-rt on a kernel
// without PREEMPT_RT), real-time set-up, the bit rates (o.check_bitrates with a bus
// file: prepare_bitrates, kExitBus / kExitBitrateSet / kExitBitrateMismatch), the ports, the
// facade, run_loop. `prog` prefixes the messages.
struct CanRun {
  int rc = kExitOk;
  std::string realtime;  // realtime_setup's words
  KernelInfo kernel;
  LoopResult loop;
  std::uint64_t period_ns = 0;
  nlohmann::json bitrates;  // prepare_bitrates' record (null when not checked)
  bool started = false;     // run_loop ran (else nothing was sent: no outputs)
};
CanRun run_on_can(const char* prog, const BusOptions& o, const ArmDrives& arm, double dt,
                  long steps, CycleController& ctl, bool record = true);

// ctrl.csv (per cycle: time, q, tau, mode, fresh bits, wake-up lateness, step time,
// feedback arrival) and ctrl_summary.json (`extra` merged in) into dir; false when one
// could not be written.
bool write_outputs(const std::filesystem::path& dir, const BusOptions& o, const CanRun& run,
                   double dt, long steps, const nlohmann::json& extra);

// The communication test's report as JSON and as the lines printed.
nlohmann::json comm_json(const CommReport& c);
std::string comm_text(const CommReport& c);

}  // namespace lwrctl::board
