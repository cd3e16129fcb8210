// lwrctl-ctrl: the controller's host program (issue 10), the program a Linux control
// board runs. The firmware cycle behind the JointDrives facade on SocketCAN interfaces,
// at the scenario's rate on an absolute-deadline loop (clock_nanosleep TIMER_ABSTIME),
// memory locked and SCHED_FIFO when permitted. SIGINT / SIGTERM: disable the drives
// (controlwords 0x0007, 0x0006, 0x0000), NMT stop, exit. The plant is another process
// (lwrctl-sim plant) or real drives.
//
// Exit codes: 0 run complete; 2 usage; 3 invalid scenario; 4 an output could not be
// written; 7 the bus failed (drive fault, lost node, interface error, a refused
// configuration); 8 the controller latched a fault (stale data): drives disabled;
// 9 interrupted (SIGINT / SIGTERM): drives disabled; 10 the drives did not come up
// within --startup-timeout (lwrctl-sim plant exits 10 when no controller comes up).
#include <poll.h>
#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "arm_bus.hpp"
#include "lwrctl/hal/can/socketcan_port.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "output.hpp"
#include "setup.hpp"
#include "socketcan_nodes.hpp"

namespace {

namespace sim = lwrctl::sim;
namespace hal = lwrctl::hal;
using nlohmann::json;

constexpr int kExitFault = 8;
constexpr int kExitInterrupted = 9;

constexpr const char* kUsage = R"(lwrctl-ctrl: the controller's host program on SocketCAN

usage:
  lwrctl-ctrl --can IFACE[,IFACE2] [--scenario] NAME|FILE [--duration S] [--no-observer]
              [--bus-layout two-fd|one-fd|one-classic] [--torque-object fine|per-mille]
              [--out DIR] [--rt-priority N] [--startup-timeout S]
              [--sdo-timeout-ms T] [--heartbeat-timeout-ms T] [--period-ms P]
              [--feedback-window-us W]

Runs the firmware controller of the scenario (case1..3 or a JSON file) through the
JointDrives facade: configure the 7 drives and the force sensor by SDO, enable them,
then one cycle per period (read the TPDOs, step, write the RPDOs and the SYNC) for the
scenario's duration. At the end (also after a signal or an error) it disables the drives
with zero torque, controlword 0x0007 (disable operation), 0x0006 (shutdown), 0x0000
(disable voltage), each once the drive reports the previous step, then sends NMT stop
(broadcast) on every bus. No quick stop is sent. The default bus layout is
two CAN FD buses (--can vcan0,vcan2); one-fd / one-classic use one interface.
Writes DIR/ctrl.csv (per cycle: time, q, tau, mode, fresh bits, wake-up lateness, step
time) and DIR/ctrl_summary.json (default DIR: out/NAME_ctrl).
--period-ms P: the loop's wall-clock period (and the SYNC period) when it must differ
from the scenario's dt: the firmware and the plant still advance dt per cycle, so the
run is the same in simulated time, slower or faster than real time (the VM tests run at
a tenth of real time: software emulation cannot carry the two processes at 1 kHz).
--feedback-window-us W: after the wake-up, wait up to W us for TPDOs not yet received
(the drives answer the SYNC of the previous write); default 0: step on what is there
(missing TPDOs are stale data for the firmware, counted as late frames).
--sdo-timeout-ms (default 50) and --heartbeat-timeout-ms (default 100) are the facade's
timeouts (a software-emulated VM stalls for tens of ms at times: its tests raise them).
SCHED_FIFO at --rt-priority (default 80) when permitted, else a message and the normal
scheduler. Exit codes: 0 complete, 2 usage, 3 scenario, 4 output, 7 bus, 8 controller
fault, 9 interrupted, 10 the drives did not come up within --startup-timeout (default 20 s).
)";

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

std::uint64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull +
         static_cast<std::uint64_t>(ts.tv_nsec);
}
void sleep_until(std::uint64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000ull);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000ull);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    if (g_stop.load()) return;
  }
}

struct Row {
  double t;
  sim::Vec7 q, tau;
  int mode;
  unsigned fresh;
  bool force_fresh;
  double late_us, step_us;
};

struct Args {
  std::vector<std::string> ifaces;
  std::string scenario, layout = "two-fd", torque_object = "fine";
  std::optional<std::string> out;
  std::optional<double> duration;
  bool observer = true;
  int rt_priority = 80;
  double startup_timeout = 20.0;
  std::optional<double> period_ms;      // wall-clock cycle; default the scenario's dt
  double feedback_window_us = 0.0;      // wait this long after the wake-up for missing TPDOs
  double sdo_timeout_ms = 50.0;         // JointDrivesConfig::sdo_timeout_ns
  double heartbeat_timeout_ms = 100.0;  // JointDrivesConfig::heartbeat_timeout_ns
};

Args parse(const std::vector<std::string>& a) {
  Args r;
  for (std::size_t i = 0; i < a.size(); ++i) {
    auto value = [&](const char* opt) {
      if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
      return a[++i];
    };
    if (a[i] == "--can") {
      r.ifaces = sim::parse_can_list(value("--can"));
    } else if (a[i] == "--scenario") {
      r.scenario = value("--scenario");
    } else if (a[i] == "--duration") {
      r.duration = sim::parse_number("--duration", value("--duration"), 0.0, 1e9, true, "s");
    } else if (a[i] == "--no-observer") {
      r.observer = false;
    } else if (a[i] == "--bus-layout") {
      r.layout = value("--bus-layout");
      (void)sim::parse_bus_layout(r.layout);
    } else if (a[i] == "--torque-object") {
      r.torque_object = value("--torque-object");
      if (r.torque_object != "fine" && r.torque_object != "per-mille")
        throw std::invalid_argument("--torque-object: expected fine or per-mille");
    } else if (a[i] == "--out") {
      r.out = value("--out");
    } else if (a[i] == "--rt-priority") {
      r.rt_priority = static_cast<int>(sim::parse_count("--rt-priority", value("--rt-priority"), 1, 99));
    } else if (a[i] == "--period-ms") {
      r.period_ms = sim::parse_number("--period-ms", value("--period-ms"), 0.1, 1000, false, "ms");
    } else if (a[i] == "--feedback-window-us") {
      r.feedback_window_us =
          sim::parse_number("--feedback-window-us", value("--feedback-window-us"), 0, 1e9, false, "us");
    } else if (a[i] == "--sdo-timeout-ms") {
      r.sdo_timeout_ms =
          sim::parse_number("--sdo-timeout-ms", value("--sdo-timeout-ms"), 0, 1e7, true, "ms");
    } else if (a[i] == "--heartbeat-timeout-ms") {
      r.heartbeat_timeout_ms = sim::parse_number("--heartbeat-timeout-ms",
                                                 value("--heartbeat-timeout-ms"), 20, 1e7, true, "ms");
    } else if (a[i] == "--startup-timeout") {
      r.startup_timeout =
          sim::parse_number("--startup-timeout", value("--startup-timeout"), 0, 1e6, true, "s");
    } else if (r.scenario.empty() && a[i].rfind("--", 0) != 0) {
      r.scenario = a[i];
    } else {
      throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
    }
  }
  if (r.ifaces.empty()) throw std::invalid_argument("--can IFACE is required");
  if (r.scenario.empty()) throw std::invalid_argument("which scenario? (see --help)");
  if (static_cast<int>(r.ifaces.size()) != sim::parse_bus_layout(r.layout).buses)
    throw std::invalid_argument("--can: the bus layout " + r.layout + " needs " +
                                std::to_string(sim::parse_bus_layout(r.layout).buses) +
                                " interface(s)");
  return r;
}

// Real-time set-up: what was granted, in words.
std::string realtime_setup(int priority) {
  std::string what;
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    what += "memory locked";
  } else {
    what += std::string("mlockall refused (") + std::strerror(errno) + "): memory not locked";
  }
  sched_param p{};
  p.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &p) == 0) {
    what += ", SCHED_FIFO priority " + std::to_string(priority);
  } else {
    what += std::string(", SCHED_FIFO not permitted (") + std::strerror(errno) +
            "; needs root or CAP_SYS_NICE / an rtprio limit): normal scheduler";
  }
  return what;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

int run(const Args& args) {
  const sim::Scenario sc = sim::load_scenario(sim::scenario_path(args.scenario));
  sim::RunOptions ro;
  ro.observer = args.observer;
  ro.duration = args.duration;
  ro.transport = "direct";  // the firmware in this process; the plant is on the bus
  const sim::RunPlan plan = sim::plan_run(sc, ro);
  sim::ControllerSetup ctl = sim::make_controller(sc, ro, plan.dt);
  const sim::RobotDescription desc = sim::load_robot(sc);
  const std::filesystem::path out_dir = args.out
                                            ? std::filesystem::path(*args.out)
                                            : std::filesystem::path("out") / (sc.name + "_ctrl");

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const std::string rt = realtime_setup(args.rt_priority);
  std::cout << "lwrctl-ctrl: " << sc.name << " on " << args.ifaces[0]
            << (args.ifaces.size() > 1 ? "," + args.ifaces[1] : "") << ", " << plan.steps
            << " cycles of " << plan.dt * 1e3 << " ms"
            << (args.period_ms ? " every " + std::to_string(*args.period_ms) + " ms of wall time"
                               : std::string())
            << "; " << rt << "\n";

  std::vector<std::unique_ptr<hal::can::SocketCanPort>> ports;
  std::array<hal::can::Port*, hal::kMaxBuses> port_ptrs{};
  for (std::size_t i = 0; i < args.ifaces.size(); ++i) {
    ports.push_back(std::make_unique<hal::can::SocketCanPort>());
    hal::can::SocketCanOptions o{};
    if (const hal::Status s = ports.back()->open(args.ifaces[i].c_str(), o);
        s != hal::Status::kOk) {
      std::cerr << "lwrctl-ctrl: cannot open " << args.ifaces[i] << ": " << hal::to_string(s)
                << " (" << std::strerror(ports.back()->last_errno()) << ")\n";
      return sim::kExitBus;
    }
    port_ptrs[i] = ports.back().get();
  }
  sim::ArmDrives arm;
  arm.rated_torque = desc.tau_max;
  hal::JointDrivesConfig cfg =
      sim::facade_config(arm, sim::parse_bus_layout(args.layout), plan.dt,
                         args.torque_object == "fine" ? hal::TorqueObject::kTargetTorqueFine
                                                      : hal::TorqueObject::kTargetTorquePerMille);
  const double period_s = args.period_ms ? *args.period_ms * 1e-3 : plan.dt;
  cfg.cycle_ns =
      static_cast<std::uint64_t>(std::llround(period_s * 1e9));  // the SYNC period on the bus
  cfg.sdo_timeout_ns = static_cast<std::uint64_t>(args.sdo_timeout_ms * 1e6);
  cfg.heartbeat_timeout_ns = static_cast<std::uint64_t>(args.heartbeat_timeout_ms * 1e6);
  hal::JointDrives jd;
  if (jd.init(std::span<hal::can::Port* const>(port_ptrs.data(), ports.size()), cfg) !=
      hal::Status::kOk) {
    std::cerr << "lwrctl-ctrl: the facade refused its configuration\n";
    return sim::kExitInternal;
  }

  const std::uint64_t period = cfg.cycle_ns;
  const std::uint64_t t0 = mono_ns();
  std::uint64_t deadline = t0;
  hal::JointFeedback fb{};
  std::array<double, hal::kJointCount> zero{};
  auto bus_time = [&] { return mono_ns() - t0; };

  // Bring-up: configure, activate; zero torque until every drive is enabled.
  if (jd.configure(bus_time()) != hal::Status::kOk) return sim::kExitBus;
  bool activating = false;
  long startup_cycles = 0;
  while (jd.state() != hal::DrivesState::kActive) {
    deadline += period;
    sleep_until(t0 + (deadline - t0));
    if (g_stop.load()) return kExitInterrupted;
    (void)jd.read(bus_time(), fb);
    if (jd.state() == hal::DrivesState::kInactive && !activating) {
      (void)jd.activate(bus_time());
      activating = true;
    }
    if (jd.state() == hal::DrivesState::kError) {
      std::cerr << "lwrctl-ctrl: bring-up failed: " << sim::describe_facade_error(jd) << "\n";
      return sim::kExitBus;
    }
    if (jd.state() == hal::DrivesState::kActive) break;
    (void)jd.write(bus_time(), zero);
    if (++startup_cycles > static_cast<long>(args.startup_timeout / period_s)) {
      std::cerr << "lwrctl-ctrl: start-up timeout: the drives did not come up within "
                << args.startup_timeout << " s (state " << static_cast<int>(jd.state()) << ", "
                << jd.config_steps_done() << "/" << jd.config_steps_total() << " SDO steps)\n";
      return sim::kExitStartTimeout;
    }
  }
  auto measurement = [&] {
    sim::Measurement m;
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      m.q[static_cast<Eigen::Index>(j)] = fb.q[j];
      m.qd[static_cast<Eigen::Index>(j)] = fb.qd[j];
    }
    m.tip_force = sim::Vec3(fb.tip_force[0], fb.tip_force[1], fb.tip_force[2]);
    m.joints_fresh = fb.fresh;
    m.force_fresh = fb.force_fresh;
    return m;
  };
  std::cout << "lwrctl-ctrl: drives enabled after " << startup_cycles << " cycles, running" << std::endl;
  // The controller starts on the feedback of the first SYNC with every drive enabled.
  const sim::Measurement first = measurement();
  sim::start_controller(sc, *ctl.transport, first, plan.dt);

  std::vector<Row> rows;
  rows.reserve(static_cast<std::size_t>(plan.steps));
  std::vector<double> late_us, step_us;
  late_us.reserve(rows.capacity());
  step_us.reserve(rows.capacity());
  long late_cycles = 0, late_frames = 0, skipped_periods = 0, k = 0;
  int rc = sim::kExitOk;
  std::string why;
  sim::Measurement m = first;
  for (; k < plan.steps; ++k) {
    if (k > 0) {
      deadline += period;
      sleep_until(deadline);
      const std::uint64_t woke = mono_ns();
      late_us.push_back(woke > deadline ? static_cast<double>(woke - deadline) * 1e-3 : 0.0);
      if (woke > deadline + period / 2) ++late_cycles;
      // Overrun by whole periods (the process was not scheduled): the missed periods are
      // dropped, not run back to back; the plant is paced by SYNC, so simulated time
      // stays the cycle count times dt.
      if (woke > deadline + period) {
        skipped_periods += static_cast<long>((woke - deadline) / period);
        deadline += (woke - deadline) / period * period;
      }
      (void)jd.read(woke - t0, fb);
      // Feedback window: read again as TPDOs arrive, keeping what each read marked fresh.
      std::uint8_t fresh = fb.fresh;
      bool force_fresh = fb.force_fresh;
      const auto window_end = woke + static_cast<std::uint64_t>(args.feedback_window_us * 1e3);
      while ((fresh != 0x7F || !force_fresh) && mono_ns() < window_end) {
        std::array<pollfd, hal::kMaxBuses> fds{};
        for (std::size_t i = 0; i < ports.size(); ++i)
          fds[i] = pollfd{ports[i]->native_handle(), POLLIN, 0};
        const std::uint64_t left = window_end - std::min(window_end, mono_ns());
        timespec ts{static_cast<time_t>(left / 1'000'000'000ull),
                    static_cast<long>(left % 1'000'000'000ull)};
        if (ppoll(fds.data(), ports.size(), &ts, nullptr) <= 0) break;
        (void)jd.read(mono_ns() - t0, fb);
        fresh = static_cast<std::uint8_t>(fresh | fb.fresh);
        force_fresh = force_fresh || fb.force_fresh;
      }
      fb.fresh = fresh;
      fb.force_fresh = force_fresh;
      m = measurement();
      if (fb.fresh != 0x7F || !fb.force_fresh) ++late_frames;
    } else {
      late_us.push_back(0.0);
    }
    if (g_stop.load()) {
      rc = kExitInterrupted;
      why = "interrupted";
      break;
    }
    if (jd.state() == hal::DrivesState::kError) {
      rc = sim::kExitBus;
      why = sim::describe_facade_error(jd);
      break;
    }
    const std::uint64_t s0 = mono_ns();
    const sim::ControllerReply& r = ctl.transport->cycle(m, plan.dt);
    std::array<double, hal::kJointCount> tau{};
    for (std::size_t j = 0; j < hal::kJointCount; ++j) tau[j] = r.tau[static_cast<Eigen::Index>(j)];
    (void)jd.write(bus_time(), tau);
    step_us.push_back(static_cast<double>(mono_ns() - s0) * 1e-3);
    rows.push_back(Row{static_cast<double>(k) * plan.dt, m.q, r.tau, static_cast<int>(r.mode),
                       fb.fresh, fb.force_fresh, late_us.back(), step_us.back()});
    if (r.mode == lwrctl::firmware::Mode::kFault) {
      rc = kExitFault;
      why = "the controller latched a fault (stale data)";
      break;
    }
  }
  // Disable (the facade's deactivate: controlwords 0x0007, 0x0006, 0x0000), then NMT
  // stop of every node (sim::end_run_on_bus, tested on the in-process bus).
  const bool disabled = sim::end_run_on_bus(
      jd, std::span<hal::can::Port* const>(port_ptrs.data(), ports.size()), bus_time(), [&] {
        deadline += period;
        sleep_until(deadline);
        return bus_time();
      });

  std::filesystem::create_directories(out_dir);
  {
    std::ofstream csv(out_dir / "ctrl.csv");
    csv << "t";
    for (int j = 1; j <= 7; ++j) csv << ",q" << j;
    for (int j = 1; j <= 7; ++j) csv << ",tau" << j;
    csv << ",mode,joints_fresh,force_fresh,late_us,step_us\n";
    csv.precision(9);
    for (const Row& r : rows) {
      csv << r.t;
      for (int j = 0; j < 7; ++j) csv << ',' << r.q[j];
      for (int j = 0; j < 7; ++j) csv << ',' << r.tau[j];
      csv << ',' << r.mode << ',' << r.fresh << ',' << (r.force_fresh ? 1 : 0) << ',' << r.late_us
          << ',' << r.step_us << '\n';
    }
    if (!csv) return sim::kExitOutput;
  }
  const hal::FacadeCounters& c = jd.counters();
  json s;
  s["scenario"] = sc.name;
  s["can"] = args.ifaces;
  s["bus_layout"] = args.layout;
  s["realtime"] = rt;
  s["feedback_window_us"] = args.feedback_window_us;
  s["period_ms"] = static_cast<double>(period) * 1e-6;
  s["dt_ms"] = plan.dt * 1e3;
  s["cycles"] = k;
  s["cycles_planned"] = plan.steps;
  s["result"] = rc == sim::kExitOk ? "ok" : why;
  s["late_cycles"] = late_cycles;  // woke more than half a period after the deadline
  s["late_frames"] = late_frames;  // cycles whose read() missed a joint's or the sensor's TPDOs
  s["skipped_periods"] = skipped_periods;  // wall-clock periods dropped after overruns
  s["wake_late_us"] = {
      {"median", quantile(late_us, 0.5)},
      {"p99", quantile(late_us, 0.99)},
      {"max", late_us.empty() ? 0.0 : *std::max_element(late_us.begin(), late_us.end())}};
  s["step_us"] = {
      {"median", quantile(step_us, 0.5)},
      {"p99", quantile(step_us, 0.99)},
      {"max", step_us.empty() ? 0.0 : *std::max_element(step_us.begin(), step_us.end())}};
  s["facade_counters"] = {{"unknown_id", c.unknown_id},
                          {"malformed", c.malformed},
                          {"wrong_bus", c.wrong_bus},
                          {"duplicate_pdo", c.duplicate_pdo}};
  s["drives_disabled_at_exit"] = disabled;
  json emcy = json::object();
  for (std::uint8_t node = 1; node <= 8; ++node) {
    if (jd.emcy().count(node) > 0) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%04X", static_cast<unsigned>(jd.emcy().last(node).code));
      emcy[std::to_string(node)] = {{"count", jd.emcy().count(node)}, {"last_code", code}};
    }
  }
  s["emcy"] = emcy;
  {
    std::ofstream f(out_dir / "ctrl_summary.json");
    f << s.dump(2) << "\n";
    if (!f) return sim::kExitOutput;
  }
  std::cout << "lwrctl-ctrl: " << (rc == sim::kExitOk ? "ok" : why) << ", " << k << "/"
            << plan.steps << " cycles, late cycles " << late_cycles << ", late frames "
            << late_frames << ", wake-up lateness p99 " << quantile(late_us, 0.99) << " us, drives "
            << (disabled ? "disabled" : "NOT disabled") << "; "
            << (out_dir / "ctrl_summary.json").string() << "\n";
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> a(argv + 1, argv + argc);
  if (a.empty() || a[0] == "--help" || a[0] == "-h") {
    std::cout << kUsage;
    return a.empty() ? sim::kExitUsage : sim::kExitOk;
  }
  try {
    return run(parse(a));
  } catch (const sim::ScenarioError& e) {
    std::cerr << "lwrctl-ctrl: scenario error: " << e.what() << "\n";
    return sim::kExitScenario;
  } catch (const std::invalid_argument& e) {
    std::cerr << "lwrctl-ctrl: " << e.what() << "\n";
    return sim::kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "lwrctl-ctrl: " << e.what() << "\n";
    return sim::kExitInternal;
  }
}
