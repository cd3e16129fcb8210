#include "bus/socketcan_plant.hpp"

#include <sched.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "bus/socketcan_nodes.hpp"
#include "lwrctl/emulated/bus_server.hpp"
#include "lwrctl/emulated/node.hpp"
#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"
#include "lwrctl/sim/runner.hpp"

namespace lwrctl::sim {

namespace em = lwrctl::emulated;
namespace can = lwrctl::hal::can;
using Clock = std::chrono::steady_clock;

namespace {

std::uint64_t bus_time_ns() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch())
          .count());
}
}  // namespace

struct SocketCanPlantTransport::Impl {
  explicit Impl(const SocketCanPlantOptions& o) : opt(o) {
    const hal::JointDrivesConfig& net = o.net;
    std::size_t buses = net.sensor.bus + 1u;
    for (std::uint8_t b : net.bus) buses = std::max<std::size_t>(buses, b + 1u);
    if (o.ifaces.size() != buses)
      throw std::invalid_argument("--can: the bus file has " + std::to_string(buses) +
                                  " bus(es), got " + std::to_string(o.ifaces.size()) +
                                  " interface(s)");
    for (const std::string& i : o.ifaces) ports.push_back(std::make_unique<LoggedSocketCan>(i));
    bus_nodes.resize(ports.size());
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      LoggedSocketCan& p = *ports[net.bus[j]];
      em::DriveConfig dc = drive_config(net, o.arm, j);
      dc.eds = o.eds[j];
      drives.push_back(std::make_unique<em::EmulatedDrive>(p, io, dc));
      drives.back()->set_pdo_format(net.pdo_format);
      bus_nodes[net.bus[j]].push_back(drives.back().get());
    }
    em::SensorConfig sc = sensor_config(net);
    sc.eds = o.eds[hal::kSensorSlot];
    sensor = std::make_unique<em::EmulatedForceSensor>(*ports[net.sensor.bus], io, sc);
    sensor->set_pdo_format(net.pdo_format);
    bus_nodes[net.sensor.bus].push_back(sensor.get());
    for (std::size_t b = 0; b < ports.size(); ++b) {
      server.add_bus(*ports[b]);
      for (em::Node* n : bus_nodes[b]) server.add(b, *n);
    }
  }

  // The program's clock and wait for the served loop.
  struct PortClock final : em::BusServer::Clock {
    explicit PortClock(const std::vector<std::unique_ptr<LoggedSocketCan>>& p) : ports(&p) {}
    bool wait(std::uint64_t timeout_ns) override {
      return wait_readable(*ports, std::chrono::nanoseconds(timeout_ns));
    }
    std::uint64_t now_ns() override { return bus_time_ns(); }
    const std::vector<std::unique_ptr<LoggedSocketCan>>* ports;
  };
  static constexpr std::uint64_t kServeWaitNs = 5'000'000;  // tick resolution on a quiet bus

  // One turn of the served loop: waits up to 5 ms for frames, handles them up to
  // SYNC number `limit` per bus (a plant that fell behind handles one SYNC per physics
  // step, as the in-process transport does in lock-step) and ticks every node, also
  // when nothing arrived (heartbeats, CiA 402 progress: emulated::BusServer).
  void serve(long limit) {
    if (server.step(clock, limit, kServeWaitNs)) last_rx = Clock::now();
  }
  // Serves until every bus has seen `target` SYNCs; false on a timeout.
  bool serve_until_syncs(long target, double timeout_s) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
    for (;;) {
      bool all = true;
      for (std::size_t b = 0; b < server.buses(); ++b) all = all && server.syncs(b) >= target;
      if (all) return true;
      if (Clock::now() > deadline) return false;
      serve(target);
    }
  }
  std::size_t enabled_count() const {
    std::size_t n = 0;
    for (const auto& d : drives)
      n += d->state() == hal::cia402::DriveState::kOperationEnabled ? 1u : 0u;
    return n;
  }
  bool all_enabled() const {
    for (const auto& d : drives)
      if (d->state() != hal::cia402::DriveState::kOperationEnabled) return false;
    return true;
  }
  long min_syncs() const { return server.min_syncs(); }

  SocketCanPlantOptions opt;
  MeasurementIo io;
  std::vector<std::unique_ptr<LoggedSocketCan>> ports;
  std::vector<std::vector<em::Node*>> bus_nodes;  // the nodes on each port
  std::vector<std::unique_ptr<em::EmulatedDrive>> drives;
  std::unique_ptr<em::EmulatedForceSensor> sensor;
  em::BusServer server;
  PortClock clock{ports};
  long cycle_syncs = 0;            // SYNC count the last cycle waited for
  std::vector<double> gaps_ms;     // wall time between the SYNCs of consecutive cycles
  std::vector<double> outside_ms;  // wall time between cycle() calls: physics, ground truth, CSV
  Clock::time_point left_at{};
  Clock::time_point last_sync_at{};
  Clock::time_point last_rx{};
};

SocketCanPlantTransport::SocketCanPlantTransport(const SocketCanPlantOptions& opt)
    : impl_(std::make_unique<Impl>(opt)) {}
SocketCanPlantTransport::~SocketCanPlantTransport() = default;

firmware::Status SocketCanPlantTransport::start(const Measurement& first) {
  Impl& s = *impl_;
  // The plant is paced by the controller from here on: page in and lock everything now
  // (the code of Bullet and of the runner would otherwise fault in during the first
  // cycles, tens of ms each from a 9p root in the VM), when permitted.
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    std::fprintf(stderr, "lwrctl-sim plant: mlockall refused (%s): memory not locked\n",
                 std::strerror(errno));
  if (s.opt.rt_priority > 0) {
    sched_param sp{};
    sp.sched_priority = s.opt.rt_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
      std::fprintf(stderr, "lwrctl-sim plant: SCHED_FIFO not permitted (%s): normal scheduler\n",
                   std::strerror(errno));
  }
  for (auto& p : s.ports) p->open();
  s.io.m = first;
  const std::uint64_t now = bus_time_ns();
  for (auto& d : s.drives) d->power_on(now);
  s.sensor->power_on(now);
  std::string nodes;
  for (std::size_t b = 0; b < s.bus_nodes.size(); ++b) {
    if (b > 0) nodes.append("; ");
    nodes.append(s.ports[b]->iface()).append(":");
    for (const em::Node* n : s.bus_nodes[b]) nodes.append(" ").append(std::to_string(n->node_id()));
  }
  std::printf("lwrctl-sim plant: nodes powered on (%s), waiting for the controller\n",
              nodes.c_str());
  std::fflush(stdout);
  const auto deadline = Clock::now() + std::chrono::duration<double>(s.opt.start_timeout_s);
  // Until a SYNC finds every drive enabled: the controller's first active read.
  for (;;) {
    const long before = s.min_syncs();
    s.serve(before + 1);
    if (s.min_syncs() > before && s.all_enabled()) break;
    if (Clock::now() > deadline) {
      char b[200];
      std::snprintf(b, sizeof b,
                    "plant: no controller configured and enabled the drives within %g s "
                    "(--startup-timeout; %ld SYNC(s) seen, %zu of 7 drives enabled)",
                    s.opt.start_timeout_s, s.min_syncs(), s.enabled_count());
      throw StartTimeout(b);
    }
  }
  s.cycle_syncs = s.min_syncs();
  s.last_sync_at = Clock::now();
  return firmware::Status::kOk;
}

const ControllerReply& SocketCanPlantTransport::cycle(const Measurement& m, double /*dt*/) {
  Impl& s = *impl_;
  const auto entered = Clock::now();
  if (s.left_at != Clock::time_point{})
    s.outside_ms.push_back(std::chrono::duration<double, std::milli>(entered - s.left_at).count());
  s.io.m = m;
  reply_ = ControllerReply{};
  if (!s.serve_until_syncs(s.cycle_syncs + 1, s.opt.sync_timeout_s)) {
    reply_.tau = s.io.applied;
    reply_.bus_fault = "plant: no SYNC for " + std::to_string(s.opt.sync_timeout_s) +
                       " s (the controller stopped)";
    return reply_;
  }
  const auto t = Clock::now();
  s.gaps_ms.push_back(std::chrono::duration<double, std::milli>(t - s.last_sync_at).count());
  s.last_sync_at = t;
  ++s.cycle_syncs;
  reply_.tau = s.io.applied;
  s.left_at = Clock::now();
  for (std::size_t j = 0; j < s.drives.size(); ++j) {
    if (s.drives[j]->state() != hal::cia402::DriveState::kOperationEnabled) {
      reply_.bus_fault = "plant: drive of joint " + std::to_string(j + 1) +
                         " left operation enabled (" +
                         hal::cia402::to_string(s.drives[j]->state()) + ")";
      break;
    }
  }
  return reply_;
}

void SocketCanPlantTransport::finish() {
  Impl& s = *impl_;
  if (s.ports.empty() || !s.ports[0]) return;
  // Plant frozen: the nodes answer the controller's deactivate and NMT stop.
  s.last_rx = Clock::now();
  for (;;) {
    bool stopped = true;
    for (auto& d : s.drives) stopped = stopped && d->nmt() == hal::cia301::NmtState::kStopped;
    if (stopped) break;
    if (Clock::now() - s.last_rx > std::chrono::duration<double>(s.opt.finish_timeout_s)) break;
    s.serve(std::numeric_limits<long>::max());
  }
  std::printf("lwrctl-sim plant: %s\n", sync_report().c_str());
}

void SocketCanPlantTransport::write_outputs(const std::filesystem::path& dir) const {
  const std::filesystem::path file = dir / "bus.log";
  std::ofstream out(file, std::ios::binary);
  for (const auto& p : impl_->ports) out << p->log();
  out.close();
  if (!out) throw OutputError("cannot write " + file.string());
}

std::string SocketCanPlantTransport::sync_report() const {
  std::vector<double> g = impl_->gaps_ms, o = impl_->outside_ms;
  if (g.empty() || o.empty()) return "no cycles";
  std::sort(g.begin(), g.end());
  std::sort(o.begin(), o.end());
  char b[300];
  std::snprintf(
      b, sizeof b,
      "%zu SYNC-paced steps, wall time between SYNCs: median %.3f ms, p99 %.3f ms, max %.3f ms; "
      "plant step + ground truth + CSV: median %.3f ms, p99 %.3f ms",
      g.size(), g[g.size() / 2], g[std::min(g.size() - 1, g.size() * 99 / 100)], g.back(),
      o[o.size() / 2], o[std::min(o.size() - 1, o.size() * 99 / 100)]);
  return b;
}

}  // namespace lwrctl::sim
