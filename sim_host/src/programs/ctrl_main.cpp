// lwrctl-ctrl: the board program's loop (firmware/boards/linux: lwrctl_board_linux, the
// same as lwrctl-board) with the controller of a simulation scenario, for the
// two-process runs against `lwrctl-sim plant` (issue 10; tests/vcan). Everything on the
// bus (bring-up, the absolute-deadline loop, mlockall / SCHED_FIFO, the kernel check, the
// end of the run, ctrl.csv / ctrl_summary.json) is board::run_on_can; this file only
// turns the scenario into the firmware controller (sim::make_controller).
//
// Exit codes: 0 run complete; 2 usage; 3 invalid scenario or bus file; 4 an output could not be
// written; 7 the bus failed (drive fault, lost node, interface error, a refused
// configuration); 8 the controller latched a fault (stale data): drives disabled;
// 9 interrupted (SIGINT / SIGTERM): drives disabled; 10 the drives did not come up
// within --startup-timeout (lwrctl-sim plant exits 10 when no controller comes up);
// 12 --require-rt and the kernel is not PREEMPT_RT.
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include "bus/arm_bus.hpp"
#include "lwrctl/board/program.hpp"
#include "lwrctl/sim/description.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "report/output.hpp"
#include "runs/setup.hpp"

namespace {

namespace sim = lwrctl::sim;
namespace hal = lwrctl::hal;
namespace board = lwrctl::board;

static_assert(board::kExitBus == sim::kExitBus &&
              board::kExitStartTimeout == sim::kExitStartTimeout &&
              board::kExitConfig == sim::kExitScenario && board::kExitOutput == sim::kExitOutput);

constexpr const char* kUsage = R"(lwrctl-ctrl: the controller of a simulation scenario on SocketCAN

usage:
  lwrctl-ctrl [--scenario] NAME|FILE [--bus BUS.json] [--can IFACE[,IFACE2]] [--duration S]
              [--max-steps N] [--no-observer] [--out DIR] [bus and loop options]

The board program's loop (lwrctl-board) with the firmware controller of the scenario
(case1..3 or a JSON file) instead of the board's hold-where-it-is configuration: the
other end is `lwrctl-sim plant` (or real drives). Configures the 7 drives and the force
sensor by SDO, enables them, then one cycle per period (read the TPDOs, step, write the
RPDOs and the SYNC) for the scenario's duration (at most --max-steps cycles, default
1000000, as lwrctl-sim run). At the end (also after a signal or an
error) it disables the drives with zero torque, controlword 0x0007 (disable operation),
0x0006 (shutdown), 0x0000 (disable voltage), each once the drive reports the previous
step, then sends NMT stop (broadcast) on every bus. No quick stop is sent.
The network is the bus file's (--bus, default the committed
firmware/boards/linux/config/bus_two_fd.json, which `lwrctl-sim plant` reads by default
too; docs/boards.md "Bus file"): interfaces, classic or FD, SYNC period, timeouts, torque
object, and per node its node-ID, bus, encoder counts, gear ratio, rated torque (and an
EDS identity checked at start-up). --can (one interface per bus of the file: other names
for them), --period-ms, --sdo-timeout-ms and --heartbeat-timeout-ms override the file's
values; --bus-layout and --torque-object are refused (the file says them). A bad bus file:
exit 3, nothing sent. Writes DIR/ctrl.csv (per cycle: time, q, tau, mode, fresh bits, wake-up
lateness, step time, feedback arrival) and DIR/ctrl_summary.json (default DIR:
out/NAME_ctrl). The VM tests run at a tenth of real time (--period-ms 10): software
emulation cannot carry the two processes at 1 kHz, and raise --sdo-timeout-ms and
--heartbeat-timeout-ms (a software-emulated VM stalls for tens of ms at times).

)";
constexpr const char* kExitHelp = R"(
exit codes: 0 complete, 2 usage, 3 scenario or bus file, 4 output, 7 bus, 8 controller fault,
9 interrupted, 10 the drives did not come up within --startup-timeout (default 20 s),
12 --require-rt and the kernel is not PREEMPT_RT.
)";

struct Args {
  board::BusOptions bus;
  std::string scenario;
  std::optional<std::string> out;
  std::optional<double> duration;
  std::optional<long long> max_steps;
  bool observer = true;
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
    if (a[i] == "--bus") {
      r.bus.bus_file = value("--bus");
    } else if (a[i] == "--scenario") {
      if (!r.scenario.empty()) throw std::invalid_argument("one scenario only");
      r.scenario = value("--scenario");
    } else if (a[i] == "--max-steps") {
      r.max_steps = static_cast<long long>(
          sim::parse_count("--max-steps", value("--max-steps"), 1, 1000000000000ull));
    } else if (a[i] == "--duration") {
      r.duration = sim::parse_number("--duration", value("--duration"), 0.0, 1e9, true, "s");
    } else if (a[i] == "--no-observer") {
      r.observer = false;
    } else if (a[i] == "--out") {
      r.out = value("--out");
    } else if (a[i].rfind("--", 0) != 0) {
      if (!r.scenario.empty()) throw std::invalid_argument("one scenario only");
      r.scenario = a[i];
    } else {
      throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
    }
  }
  if (r.scenario.empty()) throw std::invalid_argument("which scenario? (see --help)");
  if (r.bus.bus_file.empty()) r.bus.bus_file = sim::default_bus_file().string();
  // Read here, before anything is opened: a bad file is exit 3 with nothing sent.
  board::apply_bus_file(r.bus, board::load_bus_file(r.bus.bus_file));
  return r;
}

// The scenario's controller (a sim::Transport, configured) behind the board's loop.
class ScenarioController final : public board::CycleController {
 public:
  ScenarioController(const sim::Scenario& sc, sim::ControllerSetup ctl)
      : sc_(sc), ctl_(std::move(ctl)) {}
  [[nodiscard]] bool start(const hal::JointFeedback& fb, double dt, std::string& why) override {
    try {
      sim::start_controller(sc_, *ctl_.transport, measurement(fb), dt);
    } catch (const sim::ScenarioError& e) {
      why = std::string("scenario error: ") + e.what();
      return false;
    }
    return true;
  }
  [[nodiscard]] const board::CycleReply& cycle(const hal::JointFeedback& fb, double dt) override {
    const sim::ControllerReply& r = ctl_.transport->cycle(measurement(fb), dt);
    for (std::size_t j = 0; j < hal::kJointCount; ++j)
      reply_.tau[j] = r.tau[static_cast<Eigen::Index>(j)];
    reply_.mode = static_cast<int>(r.mode);
    reply_.fault = r.mode == lwrctl::firmware::Mode::kFault;
    return reply_;
  }

 private:
  static sim::Measurement measurement(const hal::JointFeedback& fb) {
    sim::Measurement m;
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      m.q[static_cast<Eigen::Index>(j)] = fb.q[j];
      m.qd[static_cast<Eigen::Index>(j)] = fb.qd[j];
    }
    m.tip_force = sim::Vec3(fb.tip_force[0], fb.tip_force[1], fb.tip_force[2]);
    m.joints_fresh = fb.fresh;
    m.force_fresh = fb.force_fresh;
    return m;
  }
  const sim::Scenario& sc_;
  sim::ControllerSetup ctl_;
  board::CycleReply reply_{};
};

int run(const Args& args) {
  const sim::Scenario sc = sim::load_scenario(sim::scenario_path(args.scenario));
  sim::RunOptions ro;
  ro.observer = args.observer;
  ro.duration = args.duration;
  if (args.max_steps) ro.limits.max_steps = *args.max_steps;
  ro.transport = "direct";  // the firmware in this process; the plant is on the bus
  const sim::RunPlan plan = sim::plan_run(sc, ro);
  ScenarioController ctl(sc, sim::make_controller(sc, ro, plan.dt));
  const std::filesystem::path out_dir = args.out
                                            ? std::filesystem::path(*args.out)
                                            : std::filesystem::path("out") / (sc.name + "_ctrl");
  std::cout << "lwrctl-ctrl: " << sc.name << " on " << args.bus.ifaces[0]
            << (args.bus.ifaces.size() > 1 ? "," + args.bus.ifaces[1] : "") << ", " << plan.steps
            << " cycles of " << plan.dt * 1e3 << " ms"
            << (args.bus.period_ms
                    ? " every " + std::to_string(*args.bus.period_ms) + " ms of wall time"
                    : std::string())
            << "\n";
  const board::CanRun run =
      board::run_on_can("lwrctl-ctrl", args.bus, args.bus.arm, plan.dt, plan.steps, ctl);
  if (!run.started) return run.rc;  // nothing was sent: no outputs
  nlohmann::json extra;
  extra["program"] = "lwrctl-ctrl";
  extra["scenario"] = sc.name;
  if (!board::write_outputs(out_dir, args.bus, run, plan.dt, plan.steps, extra))
    return sim::kExitOutput;
  const board::LoopResult& L = run.loop;
  std::cout << "lwrctl-ctrl: " << (run.rc == board::kExitOk ? "ok" : L.why) << ", " << L.cycles
            << "/" << plan.steps << " cycles, late cycles " << L.late_cycles << ", late frames "
            << L.late_frames << ", wake-up lateness p99 " << board::quantile(L.late_us, 0.99)
            << " us, drives " << (L.drives_disabled ? "disabled" : "NOT disabled") << "; "
            << (out_dir / "ctrl_summary.json").string() << "\n";
  return run.rc;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> a(argv + 1, argv + argc);
  if (a.empty() || a[0] == "--help" || a[0] == "-h") {
    std::cout << kUsage << board::kBusOptionsHelp << kExitHelp;
    return a.empty() ? sim::kExitUsage : sim::kExitOk;
  }
  try {
    return run(parse(a));
  } catch (const sim::ScenarioError& e) {
    std::cerr << "lwrctl-ctrl: scenario error: " << e.what() << "\n";
    return sim::kExitScenario;
  } catch (const board::ConfigError& e) {
    std::cerr << "lwrctl-ctrl: " << e.what() << "\n";
    return sim::kExitScenario;
  } catch (const std::invalid_argument& e) {
    std::cerr << "lwrctl-ctrl: " << e.what() << "\n";
    return sim::kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "lwrctl-ctrl: " << e.what() << "\n";
    return sim::kExitInternal;
  }
}
