#include "lwrctl/board/program.hpp"

#include <poll.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/utsname.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "lwrctl/board/bitrates.hpp"
#include "lwrctl/hal/can/socketcan_port.hpp"

namespace lwrctl::board {

using nlohmann::json;

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) { g_stop.store(true); }

std::uint64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull +
         static_cast<std::uint64_t>(ts.tv_nsec);
}
timespec to_timespec(std::uint64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1'000'000'000ull);
  ts.tv_nsec = static_cast<long>(t_ns % 1'000'000'000ull);
  return ts;
}

// CLOCK_MONOTONIC from the start of the run; absolute deadlines (clock_nanosleep
// TIMER_ABSTIME), so a late wake-up does not shift the following cycles.
class LinuxClock final : public LoopClock {
 public:
  explicit LinuxClock(const std::vector<std::unique_ptr<hal::can::SocketCanPort>>& ports)
      : t0_(mono_ns()) {
    for (const auto& p : ports) fds_.push_back(pollfd{p->native_handle(), POLLIN, 0});
  }
  std::uint64_t now_ns() override { return mono_ns() - t0_; }
  void sleep_until(std::uint64_t t_ns) override {
    const timespec ts = to_timespec(t0_ + t_ns);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
      if (g_stop.load()) return;
    }
  }
  bool wait_frames(std::uint64_t until_ns) override {
    const std::uint64_t now = now_ns();
    const timespec ts = to_timespec(until_ns > now ? until_ns - now : 0);
    return ppoll(fds_.data(), fds_.size(), &ts, nullptr) > 0;
  }
  bool stop_requested() override { return g_stop.load(); }

 private:
  std::uint64_t t0_;
  std::vector<pollfd> fds_;
};

std::string read_first_line(const char* path) {
  std::ifstream f(path);
  std::string s;
  std::getline(f, s);
  return s;
}

// --heartbeat-timeout-ms against the producer time it consumes (a bus file's
// heartbeat_producer_ms, else the facade's default): at least two producer periods, the
// bus file's own rule (CiA 301: a shorter consumer time reports a lost node every period).
void check_heartbeat_timeout(double timeout_ms, double producer_ms) {
  if (timeout_ms < 2.0 * producer_ms)
    throw std::invalid_argument(
        "--heartbeat-timeout-ms: expected at least 2 x the heartbeat producer time " +
        std::to_string(static_cast<int>(producer_ms)) +
        " ms = " + std::to_string(static_cast<int>(2.0 * producer_ms)) + " ms");
}

}  // namespace

void refuse_repeated_options(const std::vector<std::string>& args) {
  for (auto it = args.begin(); it != args.end(); ++it)
    if (it->rfind("--", 0) == 0 && std::find(args.begin(), it, *it) != it)
      throw std::invalid_argument(*it + " is given twice");
}

double parse_number(const char* opt, const std::string& v, double lo, double hi, const char* unit) {
  std::size_t used = 0;
  double x = 0;
  bool ok = !v.empty();
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    ok = false;
  }
  if (!ok || used != v.size() || !std::isfinite(x) || x < lo || x > hi) {
    std::ostringstream m;
    m << opt << ": expected a number in [" << lo << ", " << hi << "]" << (*unit != '\0' ? " " : "")
      << unit << ", got '" << v.substr(0, 40) << "'";
    throw std::invalid_argument(m.str());
  }
  return x;
}

std::vector<std::string> parse_can_list(const std::string& list) {
  std::vector<std::string> out;
  std::stringstream ss(list);
  for (std::string s; std::getline(ss, s, ',');)
    if (!s.empty()) out.push_back(s);
  if (out.empty() || out.size() > hal::kMaxBuses)
    throw std::invalid_argument("--can: expected one or two interfaces, like vcan0 or vcan0,vcan2");
  // The bus file's rule for its interface names: distinct, 1-15 characters (IFNAMSIZ).
  for (std::size_t i = 0; i < out.size(); ++i) {
    if (out[i].size() > 15)
      throw std::invalid_argument("--can: interface name '" + out[i] +
                                  "' is longer than 15 characters");
    for (std::size_t k = 0; k < i; ++k)
      if (out[k] == out[i])
        throw std::invalid_argument("--can: interface '" + out[i] +
                                    "' is given twice (one interface per bus)");
  }
  return out;
}

const char* const kBusOptionsHelp = R"(bus and loop options:
  --can IFACE[,IFACE2]      the SocketCAN interface(s) (two for two-fd); with a bus file,
                            other names for its buses (as many as it has)
  --bus-layout L            two-fd (default: joints 1-4 on the first bus, 5-7 and the
                            sensor on the second, CAN FD + BRS), one-fd, one-classic
                            (not with a bus file: its nodes say it)
  --torque-object T         fine (0x2071, 0.1 mN m; default) or per-mille (0x6071)
                            (not with a bus file)
  --period-ms P             the loop's wall-clock period (and the SYNC period) when it
                            must differ from dt: the controller still advances dt per cycle
                            (with a bus file: over its sync_period_ms)
  --feedback-window-us W    after the wake-up, wait up to W us for TPDOs not yet received
                            (default 0: step on what is there; missing TPDOs are stale data)
  --sdo-timeout-ms T        the facade's SDO timeout (default 50; with a bus file, over
                            its file-level and per-node values)
  --heartbeat-timeout-ms T  the facade's heartbeat timeout (default 100; likewise)
  --startup-timeout S       the drives must be enabled within S s (default 20)
  --rt-priority N           SCHED_FIFO priority when permitted (default 80)
  --require-rt              refuse to run (exit 12) unless the kernel is PREEMPT_RT
)";

bool parse_bus_option(const std::vector<std::string>& a, std::size_t& i, BusOptions& r) {
  auto value = [&](const char* opt) {
    if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
    return a[++i];
  };
  const std::string& o = a[i];
  if (o != "--rt-priority" && o != "--require-rt" && o != "--feedback-window-us" &&
      o != "--startup-timeout")
    r.given.push_back(o);
  if (o == "--can") {
    r.ifaces = parse_can_list(value("--can"));
  } else if (o == "--bus-layout") {
    r.layout = value("--bus-layout");
    (void)parse_bus_layout(r.layout);
  } else if (o == "--torque-object") {
    r.torque_object = value("--torque-object");
    (void)parse_torque_object(r.torque_object);
  } else if (o == "--rt-priority") {
    const double p = parse_number("--rt-priority", value("--rt-priority"), 1, 99, "");
    if (p != std::floor(p)) throw std::invalid_argument("--rt-priority: expected a whole number");
    r.rt_priority = static_cast<int>(p);
  } else if (o == "--require-rt") {
    r.require_rt = true;
  } else if (o == "--period-ms") {
    r.period_ms = parse_number("--period-ms", value("--period-ms"), 0.1, 1000, "ms");
  } else if (o == "--feedback-window-us") {
    r.feedback_window_us =
        parse_number("--feedback-window-us", value("--feedback-window-us"), 0, 1e9, "us");
  } else if (o == "--sdo-timeout-ms") {
    r.sdo_timeout_ms = parse_number("--sdo-timeout-ms", value("--sdo-timeout-ms"), 1e-3, 1e7, "ms");
  } else if (o == "--heartbeat-timeout-ms") {
    r.heartbeat_timeout_ms =
        parse_number("--heartbeat-timeout-ms", value("--heartbeat-timeout-ms"), 20, 1e7, "ms");
  } else if (o == "--startup-timeout") {
    r.startup_timeout =
        parse_number("--startup-timeout", value("--startup-timeout"), 1e-3, 1e6, "s");
  } else {
    return false;
  }
  return true;
}

void check_bus_options(const BusOptions& o) {
  if (o.facade) {
    for (const std::string& g : o.given)
      if (g == "--bus-layout" || g == "--torque-object")
        throw std::invalid_argument(g + ": the bus file " + o.bus_file +
                                    " says this (one or the other)");
    return;
  }
  if (o.ifaces.empty()) throw std::invalid_argument("--can IFACE is required");
  check_heartbeat_timeout(o.heartbeat_timeout_ms, hal::JointDrivesConfig{}.heartbeat_producer_ms);
  const int buses = parse_bus_layout(o.layout).buses;
  if (static_cast<int>(o.ifaces.size()) != buses)
    throw std::invalid_argument("--can: the bus layout " + o.layout + " needs " +
                                std::to_string(buses) + " interface(s)");
}

void apply_bus_file(BusOptions& o, const BusFile& b) {
  auto given = [&](const char* opt) {
    return std::find(o.given.begin(), o.given.end(), opt) != o.given.end();
  };
  hal::JointDrivesConfig c = b.facade;
  if (given("--can")) {
    if (o.ifaces.size() != b.ifaces.size())
      throw std::invalid_argument("--can: the bus file " + o.bus_file + " has " +
                                  std::to_string(b.ifaces.size()) + " bus(es), got " +
                                  std::to_string(o.ifaces.size()) + " interface(s)");
  } else {
    o.ifaces = b.ifaces;
  }
  if (o.period_ms) c.cycle_ns = static_cast<std::uint64_t>(std::llround(*o.period_ms * 1e6));
  // The command-line timeouts are this set-up's (e.g. a slow emulation): they replace
  // the file's, the per-node ones too.
  if (given("--sdo-timeout-ms")) {
    c.sdo_timeout_ns = static_cast<std::uint64_t>(o.sdo_timeout_ms * 1e6);
    for (hal::NodeSettings& n : c.per_node) n.sdo_timeout_ns = 0;
  }
  if (given("--heartbeat-timeout-ms")) {
    check_heartbeat_timeout(o.heartbeat_timeout_ms, c.heartbeat_producer_ms);
    c.heartbeat_timeout_ns = static_cast<std::uint64_t>(o.heartbeat_timeout_ms * 1e6);
    for (hal::NodeSettings& n : c.per_node) n.heartbeat_timeout_ns = 0;
  }
  o.facade = c;
  o.arm = b.arm;
  o.identity = b.identity;
  o.rates = b.rates;
  o.fd = b.fd;
  check_bus_options(o);
}

KernelInfo read_kernel_info() {
  KernelInfo k;
  utsname u{};
  if (uname(&u) == 0) {
    k.version = u.version;
    k.machine = u.machine;
  }
  k.rt = classify_kernel(read_first_line("/sys/kernel/realtime"), k.version);
  return k;
}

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

void install_stop_signals() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}

CanRun run_on_can(const char* prog, const BusOptions& o, const ArmDrives& arm, double dt,
                  long steps, CycleController& ctl, bool record) {
  CanRun run;
  run.kernel = read_kernel_info();
  std::cout << prog << ": kernel " << kernel_rt_name(run.kernel.rt)
            << " (uname -v: " << run.kernel.version << ")\n";
  if (run.kernel.rt != KernelRt::kPreemptRt) {
    if (o.require_rt) {
      std::cerr << prog << ": --require-rt: the kernel is not PREEMPT_RT; nothing was sent\n";
      run.rc = kExitNotRealtime;
      return run;
    }
    std::cerr << prog << ": warning: the kernel is not PREEMPT_RT: wake-up lateness can reach"
              << " milliseconds under load (--require-rt refuses to run)\n";
  }
  install_stop_signals();
  run.realtime = realtime_setup(o.rt_priority);
  std::cout << prog << ": " << run.realtime << "\n";

  // The bit rates, before a bus is opened (nothing is sent when they are refused).
  if (o.check_bitrates && !o.rates.empty()) {
    RtNetlinkLinks links;
    if (const int e = links.open(); e != 0) {
      std::cerr << prog << ": cannot open an rtnetlink socket: " << std::strerror(e)
                << "; nothing was sent\n";
      run.rc = kExitBus;
      return run;
    }
    const BitrateResult b = prepare_bitrates(prog, links, o.ifaces, o.rates, o.fd, o.set_bitrates,
                                             std::cout, std::cerr);
    run.bitrates = b.record;
    if (b.rc != kExitOk) {
      run.rc = b.rc;
      return run;
    }
  }

  std::vector<std::unique_ptr<hal::can::SocketCanPort>> ports;
  std::array<hal::can::Port*, hal::kMaxBuses> port_ptrs{};
  for (std::size_t i = 0; i < o.ifaces.size(); ++i) {
    ports.push_back(std::make_unique<hal::can::SocketCanPort>());
    hal::can::SocketCanOptions so{};
    if (const hal::Status s = ports.back()->open(o.ifaces[i].c_str(), so); s != hal::Status::kOk) {
      std::cerr << prog << ": cannot open " << o.ifaces[i] << ": " << hal::to_string(s) << " ("
                << std::strerror(ports.back()->last_errno()) << ")\n";
      run.rc = kExitBus;
      return run;
    }
    port_ptrs[i] = ports.back().get();
  }
  hal::JointDrivesConfig cfg;
  if (o.facade) {
    cfg = *o.facade;  // the bus file's
  } else {
    cfg = facade_config(arm, parse_bus_layout(o.layout), dt, parse_torque_object(o.torque_object));
    const double period_s = o.period_ms ? *o.period_ms * 1e-3 : dt;
    cfg.cycle_ns = static_cast<std::uint64_t>(std::llround(period_s * 1e9));  // the SYNC period
    cfg.sdo_timeout_ns = static_cast<std::uint64_t>(o.sdo_timeout_ms * 1e6);
    cfg.heartbeat_timeout_ns = static_cast<std::uint64_t>(o.heartbeat_timeout_ms * 1e6);
  }
  run.period_ns = cfg.cycle_ns;
  const std::span<hal::can::Port* const> span(port_ptrs.data(), ports.size());
  hal::JointDrives jd;
  if (jd.init(span, cfg) != hal::Status::kOk) {
    std::cerr << prog << ": the facade refused its configuration\n";
    run.rc = kExitInternal;
    return run;
  }
  LoopOptions lo;
  lo.steps = steps;
  lo.dt = dt;
  lo.period_ns = cfg.cycle_ns;
  lo.feedback_window_ns = static_cast<std::uint64_t>(o.feedback_window_us * 1e3);
  lo.startup_timeout_s = o.startup_timeout;
  lo.record = record;
  lo.identity = o.identity;
  lo.sdo_timeout_ns = cfg.sdo_timeout_ns;
  lo.on_running = [prog](long cycles) {
    std::cout << prog << ": drives enabled after " << cycles << " cycles, running" << std::endl;
  };
  LinuxClock clock(ports);
  run.started = true;
  run.loop = run_loop(jd, span, clock, ctl, lo);
  run.rc = run.loop.rc;
  if (run.rc != kExitOk) std::cerr << prog << ": " << run.loop.why << "\n";
  return run;
}

bool write_outputs(const std::filesystem::path& dir, const BusOptions& o, const CanRun& run,
                   double dt, long steps, const json& extra) {
  std::filesystem::create_directories(dir);
  const LoopResult& L = run.loop;
  {
    std::ofstream csv(dir / "ctrl.csv");
    csv << "t";
    for (int j = 1; j <= 7; ++j) csv << ",q" << j;
    for (int j = 1; j <= 7; ++j) csv << ",tau" << j;
    csv << ",mode,joints_fresh,force_fresh,late_us,step_us,feedback_us\n";
    // max_digits10: every double reads back as the same bits, so two runs (the x86-64 and
    // the aarch64 build, vcan.board_aarch64_matches_x86) compare exactly.
    csv.precision(17);
    for (const CycleRecord& r : L.rows) {
      csv << r.t;
      for (std::size_t j = 0; j < 7; ++j) csv << ',' << r.q[j];
      for (std::size_t j = 0; j < 7; ++j) csv << ',' << r.tau[j];
      csv << ',' << r.mode << ',' << r.fresh << ',' << (r.force_fresh ? 1 : 0) << ',' << r.late_us
          << ',' << r.step_us << ',' << r.feedback_us << '\n';
    }
    if (!csv) return false;
  }
  json s = extra;
  s["can"] = o.ifaces;
  if (o.facade) {
    s["bus_file"] = o.bus_file;
  } else {
    s["bus_layout"] = o.layout;
  }
  s["realtime"] = run.realtime;
  if (!run.bitrates.is_null()) s["bitrates"] = run.bitrates;
  s["kernel"] = {{"rt", kernel_rt_name(run.kernel.rt)},
                 {"uname_v", run.kernel.version},
                 {"machine", run.kernel.machine}};
  s["feedback_window_us"] = o.feedback_window_us;
  s["period_ms"] = static_cast<double>(run.period_ns) * 1e-6;
  s["dt_ms"] = dt * 1e3;
  s["startup_cycles"] = L.startup_cycles;
  s["cycles"] = L.cycles;
  s["cycles_planned"] = steps;
  s["result"] = run.rc == kExitOk ? "ok" : L.why;
  s["late_cycles"] = L.late_cycles;
  s["late_frames"] = L.late_frames;
  s["lost_feedback"] = L.lost_feedback;
  s["skipped_periods"] = L.skipped_periods;
  s["wake_late_us"] = {
      {"median", quantile(L.late_us, 0.5)},
      {"p99", quantile(L.late_us, 0.99)},
      {"max", L.late_us.empty() ? 0.0 : *std::max_element(L.late_us.begin(), L.late_us.end())}};
  s["step_us"] = {
      {"median", quantile(L.step_us, 0.5)},
      {"p99", quantile(L.step_us, 0.99)},
      {"max", L.step_us.empty() ? 0.0 : *std::max_element(L.step_us.begin(), L.step_us.end())}};
  s["drives_disabled_at_exit"] = L.drives_disabled;
  s["facade_counters"] = {{"unknown_id", L.counters.unknown_id},
                          {"malformed", L.counters.malformed},
                          {"wrong_bus", L.counters.wrong_bus},
                          {"duplicate_pdo", L.counters.duplicate_pdo}};
  json emcy = json::object();
  for (std::size_t node = 1; node < L.emcy_count.size(); ++node) {
    if (L.emcy_count[node] > 0) {
      char code[8];
      std::snprintf(code, sizeof code, "0x%04X", static_cast<unsigned>(L.emcy_last[node]));
      emcy[std::to_string(node)] = {{"count", L.emcy_count[node]}, {"last_code", code}};
    }
  }
  s["emcy"] = emcy;
  std::ofstream f(dir / "ctrl_summary.json");
  f << s.dump(2) << "\n";
  return static_cast<bool>(f);
}

json comm_json(const CommReport& c) {
  return {
      {"cycles", c.cycles},
      {"in_time", c.in_time},
      {"share_in_time", c.share},
      {"lost_feedback", c.lost_feedback},
      {"verdict", verdict_name(c.verdict)},
      {"wake_late_us", {{"p50", c.late_p50_us}, {"p99", c.late_p99_us}, {"max", c.late_max_us}}},
      {"feedback_us",
       {{"p50", c.feedback_p50_us}, {"p99", c.feedback_p99_us}, {"max", c.feedback_max_us}}}};
}

std::string comm_text(const CommReport& c) {
  char b[512];
  std::snprintf(b, sizeof b,
                "communication test: %ld cycles, feedback in time in %ld (%.2f %%), %ld joint or "
                "sensor feedbacks lost\n"
                "  wake-up lateness p50 %.1f us, p99 %.1f us, max %.1f us\n"
                "  feedback after the wake-up p50 %.1f us, p99 %.1f us, max %.1f us\n"
                "  verdict: %s%s\n",
                c.cycles, c.in_time, 100.0 * c.share, c.lost_feedback, c.late_p50_us, c.late_p99_us,
                c.late_max_us, c.feedback_p50_us, c.feedback_p99_us, c.feedback_max_us,
                verdict_name(c.verdict),
                c.verdict == CommVerdict::kOk ? " (at least 95 % in time)"
                : c.verdict == CommVerdict::kWarning
                    ? " (below 95 % in time: check the network "
                      "and the real-time set-up)"
                    : " (below 90 % in time: not fit for control)");
  return b;
}

}  // namespace lwrctl::board
