// lwrctl-board: the controller on a Linux control board (issue 20), with no simulation in
// it: the firmware cycle behind the JointDrives facade on SocketCAN interfaces, one cycle
// per period on an absolute-deadline loop, memory locked and SCHED_FIFO when permitted
// (board::run_on_can, board::run_loop). Links model, firmware, hal and the SocketCAN port.
// --communication-test: zero-torque cycles measuring whether the feedback arrives in time
// (as libfranka's communication_test), the first thing to run on a new board.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "controller_file.hpp"
#include "firmware_controller.hpp"
#include "lwrctl/board/config_file.hpp"
#include "lwrctl/board/program.hpp"
#include "lwrctl/firmware/paper_cases.hpp"

namespace {

namespace board = lwrctl::board;
namespace fw = lwrctl::firmware;

constexpr const char* kUsage = R"(lwrctl-board: the controller on a Linux control board (SocketCAN)

usage:
  lwrctl-board --can IFACE[,IFACE2] [--stack case1|case2|case3] [--duration S]
               [--dt S] [--no-observer] [--out DIR] [bus and loop options]
  lwrctl-board --bus BUS.json [--controller CONTROLLER.json] [--duration S] [--out DIR]
               [--set-bitrates] [--feedback-window-us W] [--startup-timeout S]
               [--rt-priority N] [--require-rt]
  lwrctl-board --communication-test (--can IFACE[,IFACE2] | --bus BUS.json) [--duration S]
               [--dt S] [--out DIR] [bus and loop options]

Configures the 7 drives and the force sensor by SDO, enables them, then runs the firmware
controller of the stack (the paper's Case I, II or III; default case1) one cycle per
period for --duration seconds (default 10, at most 3600): read the TPDOs, step, write the
RPDOs and the SYNC. The controller holds the arm where it is at the first feedback with
every drive enabled (task targets from the nominal model at the measured q, null-space
target q, zero contact force), with the firmware's default gains; dt (--dt, default
0.001 s) is its time step. At the end (also after SIGINT / SIGTERM or an error) it
disables the drives with zero torque, controlword 0x0007 (disable operation), 0x0006
(shutdown), 0x0000 (disable voltage), each once the drive reports the previous step,
then sends NMT stop (broadcast) on every bus. No quick stop is sent.
--controller FILE: the stack, dt and the controller's values that differ from the
firmware's defaults (gains, fixed targets, null space, observer, fallback, safety, sensing,
loop design, collision; docs/boards.md "Controller file"); every value is checked by the
firmware's own configure() before any bus is opened. --bus FILE: the interfaces, bit
rates, classic or FD, SYNC period, timeouts, torque object and per node its node-ID, bus,
encoder counts, gear ratio, rated torque, optionally an EDS file whose identity is
checked against 0x1000 / 0x1018 at start-up (docs/boards.md "Bus file"), instead of
--bus-layout and --torque-object; --can (as many interfaces as the file has buses: other
names for them), --period-ms, --sdo-timeout-ms, --heartbeat-timeout-ms given beside it
override the file's values. A bad file: exit 3 naming the file and the key; nothing is
sent on the bus.
Bit rates (with --bus): before a bus is opened, each interface is read back over
rtnetlink; a CAN interface whose bit rate, data bit rate or FD mode differs from the
file's is refused (exit 14, naming the interface, the file's and the interface's value;
nothing sent). --set-bitrates sets them first, as `ip link set IFACE type can bitrate B
dbitrate D fd on` does (link down, bit timing, link up; needs CAP_NET_ADMIN: a refusal
is exit 13 naming the interface and the kernel's error). A virtual interface (vcan,
vxcan) has no bit timing: one line says the bit rates were not checked (not set) on it,
and the run goes on. An interface that cannot be read (no such device): exit 7.
Before anything is sent it checks the kernel: PREEMPT_RT (/sys/kernel/realtime, uname -v)
or a warning; --require-rt refuses to run without it.

--communication-test: the same bring-up, then zero torque for --duration seconds (default
10): the share of cycles whose feedback (every joint's and the sensor's TPDOs) arrived in
time (by the read after the wake-up, or within --feedback-window-us), the wake-up
lateness and feedback arrival percentiles, the lost feedbacks; verdict ok (>= 95 %),
warning (< 95 %) or insufficient (< 90 %, exit 11).

Writes DIR/ctrl.csv (per cycle: time, q, tau, mode, fresh bits, wake-up lateness, step
time, feedback arrival) and DIR/ctrl_summary.json (default DIR: out/board, or
out/board_comm for the communication test).

)";

constexpr const char* kExitHelp = R"(
exit codes: 0 run complete (communication test: ok or warning), 2 usage, 3 a bad
configuration file, or the controller refused its configuration or start, 4 an output
could not be written, 7 the bus failed (drive fault, lost node, interface error, a
refused configuration), 8 the controller latched a fault (stale data): drives disabled,
9 interrupted (SIGINT / SIGTERM): drives disabled, 10 the drives did not come up within
--startup-timeout, 11 communication test insufficient, 12 --require-rt and the kernel
is not PREEMPT_RT, 13 --set-bitrates: the kernel refused to set an interface's bit
rates (EPERM without CAP_NET_ADMIN, ...), 14 an interface's bit rates or FD mode differ
from the bus file (read back before, or after --set-bitrates); 13 and 14: nothing
was sent.
)";

struct Args {
  board::BusOptions bus;
  std::string stack = "case1";
  double duration = 10.0, dt = 1e-3;
  bool observer = true, comm_test = false;
  std::optional<std::string> out, controller_file;
  bool stack_given = false, dt_given = false;
};

Args parse(const std::vector<std::string>& a) {
  Args r;
  board::refuse_repeated_options(a);
  for (std::size_t i = 0; i < a.size(); ++i) {
    auto value = [&](const char* opt) {
      if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
      return a[++i];
    };
    if (board::parse_bus_option(a, i, r.bus)) continue;
    if (a[i] == "--controller") {
      r.controller_file = value("--controller");
    } else if (a[i] == "--bus") {
      r.bus.bus_file = value("--bus");
    } else if (a[i] == "--stack") {
      r.stack_given = true;
      r.stack = value("--stack");
      if (r.stack != "case1" && r.stack != "case2" && r.stack != "case3")
        throw std::invalid_argument("--stack: expected case1, case2 or case3");
    } else if (a[i] == "--duration") {
      r.duration = board::parse_number("--duration", value("--duration"), 1e-3, 3600, "s");
    } else if (a[i] == "--dt") {
      r.dt_given = true;
      r.dt = board::parse_number("--dt", value("--dt"), 1e-4, 0.1, "s");
    } else if (a[i] == "--no-observer") {
      r.observer = false;
    } else if (a[i] == "--set-bitrates") {
      r.bus.set_bitrates = true;
    } else if (a[i] == "--communication-test") {
      r.comm_test = true;
    } else if (a[i] == "--out") {
      r.out = value("--out");
    } else {
      throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
    }
  }
  if (r.controller_file && (r.stack_given || r.dt_given))
    throw std::invalid_argument("--stack / --dt: the controller file says this (one or the other)");
  if (r.bus.set_bitrates && r.bus.bus_file.empty())
    throw std::invalid_argument("--set-bitrates: the bit rates are the bus file's: needs --bus");
  r.bus.check_bitrates = true;  // with a bus file (run_on_can)
  if (r.controller_file && r.comm_test)
    throw std::invalid_argument("--communication-test runs zero torque: no --controller");
  if (r.comm_test && (r.stack_given || !r.observer))
    throw std::invalid_argument(std::string(r.stack_given ? "--stack" : "--no-observer") +
                                ": --communication-test runs zero torque, no controller");
  if (!r.bus.bus_file.empty()) {
    // Read here, before anything is opened: a bad file is exit 3 with nothing sent.
    board::apply_bus_file(r.bus, board::load_bus_file(r.bus.bus_file));
  } else {
    board::check_bus_options(r.bus);
  }
  return r;
}

template <class Stack>
std::unique_ptr<board::CycleController> make_controller(const Args& a, const nlohmann::json* file,
                                                        double& dt) {
  const lwrctl::model::Params mp = lwrctl::model::nominal_params();
  if (file) {
    // Checked here by the firmware's configure(), before any bus is opened.
    const board::ControllerFile<Stack> f =
        board::load_controller_file<Stack>(*a.controller_file, *file);
    dt = f.dt;
    fw::Config<Stack> cfg = f.base();
    if (!a.observer) cfg.observer.compensation = false;
    return std::make_unique<board::FirmwareController<Stack>>(mp, cfg, f.targets);
  }
  fw::Config<Stack> cfg = fw::default_config<Stack>();
  cfg.observer.compensation = a.observer;
  // The defaults at --dt, checked by the firmware's configure() at the ready pose before
  // any bus is opened (the controller configures at the first feedback, with the drives
  // enabled): the defaults' joint dampings are for dt <= 1 ms.
  fw::Config<Stack> trial = cfg;
  trial.nominal_dt = dt;
  board::hold_targets<Stack>(mp, fw::ready_pose(), trial);
  if (const fw::Status st = fw::Controller<Stack>(mp).configure(trial); st != fw::Status::kOk)
    throw std::invalid_argument("--dt " + std::to_string(dt) +
                                " s: the firmware's configure() refuses its default gains at "
                                "this dt (" +
                                fw::status_name(st) +
                                "); a --controller file sets dt and the gains for it "
                                "(docs/boards.md)");
  return std::make_unique<board::FirmwareController<Stack>>(mp, cfg);
}

int run(const Args& a) {
  std::unique_ptr<board::CycleController> ctl;
  std::optional<nlohmann::json> file;
  std::string stack = a.stack;
  double dt = a.dt;
  if (a.controller_file) {
    file = board::load_json_object(*a.controller_file);
    stack = board::controller_file_stack(*a.controller_file, *file);
  }
  const nlohmann::json* fp = file ? &*file : nullptr;
  if (a.comm_test) {
    ctl = std::make_unique<board::ZeroTorque>();
  } else if (stack == "case1") {
    ctl = make_controller<fw::CaseI>(a, fp, dt);
  } else if (stack == "case2") {
    ctl = make_controller<fw::CaseII>(a, fp, dt);
  } else {
    ctl = make_controller<fw::CaseIII>(a, fp, dt);
  }
  const long steps = std::max(1L, std::lround(a.duration / dt));
  board::ArmDrives arm;
  arm.rated_torque = lwrctl::model::nominal_params().tau_max;
  std::cout << "lwrctl-board: " << (a.comm_test ? "communication test" : stack) << ", " << steps
            << " cycles of " << dt * 1e3 << " ms\n";
  const board::CanRun run = board::run_on_can("lwrctl-board", a.bus, arm, dt, steps, *ctl);
  if (!run.started) return run.rc;  // nothing was sent: no outputs
  nlohmann::json extra;
  extra["program"] = "lwrctl-board";
  extra["mode"] = a.comm_test ? "communication-test" : stack;
  if (a.controller_file) extra["controller_file"] = *a.controller_file;
  int rc = run.rc;
  std::optional<board::CommReport> comm;
  if (a.comm_test && run.rc == board::kExitOk) {
    comm = board::communication_report(run.loop);
    extra["communication_test"] = board::comm_json(*comm);
    std::cout << board::comm_text(*comm);
    if (comm->verdict == board::CommVerdict::kInsufficient) rc = board::kExitCommInsufficient;
  }
  const std::filesystem::path dir =
      a.out ? std::filesystem::path(*a.out)
            : std::filesystem::path(a.comm_test ? "out/board_comm" : "out/board");
  if (!board::write_outputs(dir, a.bus, run, dt, steps, extra)) {
    std::cerr << "lwrctl-board: cannot write " << dir.string() << "\n";
    return board::kExitOutput;
  }
  std::cout << "lwrctl-board: " << (run.rc == board::kExitOk ? "ok" : run.loop.why) << ", "
            << run.loop.cycles << "/" << steps << " cycles, late cycles " << run.loop.late_cycles
            << ", late frames " << run.loop.late_frames << ", drives "
            << (run.loop.drives_disabled ? "disabled" : "NOT disabled") << "; "
            << (dir / "ctrl_summary.json").string() << "\n";
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> a(argv + 1, argv + argc);
  if (a.empty() || a[0] == "--help" || a[0] == "-h") {
    std::cout << kUsage << board::kBusOptionsHelp << kExitHelp;
    return a.empty() ? board::kExitUsage : board::kExitOk;
  }
  try {
    return run(parse(a));
  } catch (const board::ConfigError& e) {
    std::cerr << "lwrctl-board: " << e.what() << "\n";
    return board::kExitConfig;
  } catch (const std::invalid_argument& e) {
    std::cerr << "lwrctl-board: " << e.what() << "\n";
    return board::kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "lwrctl-board: " << e.what() << "\n";
    return board::kExitInternal;
  }
}
