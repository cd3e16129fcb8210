#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/joint_drives.hpp"
#include "lwrctl/sim/canopen_transport.hpp"
#include "lwrctl/sim/runner.hpp"

namespace lwrctl::sim {

namespace hal = lwrctl::hal;
namespace can = lwrctl::hal::can;
namespace em = lwrctl::emulated;

namespace {

// The nodes' side of the plant: the measurement of this cycle, the torque applied.
class MeasurementIo final : public em::JointPlantIo, public em::TipForceSource {
 public:
  Measurement m;
  Vec7 applied = Vec7::Zero();
  [[nodiscard]] double position(int j) const override { return m.q[j]; }
  [[nodiscard]] double velocity(int j) const override { return m.qd[j]; }
  [[nodiscard]] double torque(int j) const override { return applied[j]; }
  void set_torque(int j, double t) override { applied[j] = t; }
  [[nodiscard]] std::array<double, 3> tip_force() const override {
    return {m.tip_force[0], m.tip_force[1], m.tip_force[2]};
  }
};

class CandumpLog final : public can::FrameMonitor {
 public:
  explicit CandumpLog(std::string iface) : iface_(std::move(iface)) {}
  void on_delivered(const can::Frame& f, std::size_t) noexcept override {
    std::array<char, can::kCandumpLineMax> line{};
    std::size_t n = 0;
    if (can::format_candump(f, iface_, line, n) == hal::Status::kOk) {
      try {
        text.append(line.data(), n);
      } catch (...) {
        ++lost;
      }
    } else {
      ++lost;
    }
  }
  std::string text;
  std::size_t lost = 0;

 private:
  std::string iface_;
};

std::int32_t le32(const can::Frame& f, std::size_t at) {
  const std::uint32_t u = static_cast<std::uint32_t>(f.data[at]) | (static_cast<std::uint32_t>(f.data[at + 1]) << 8) |
                          (static_cast<std::uint32_t>(f.data[at + 2]) << 16) |
                          (static_cast<std::uint32_t>(f.data[at + 3]) << 24);
  return static_cast<std::int32_t>(u);
}

const char* error_name(hal::DrivesError e) {
  switch (e) {
    case hal::DrivesError::kNone: return "none";
    case hal::DrivesError::kSdoAbort: return "SDO abort";
    case hal::DrivesError::kSdoTimeout: return "SDO timeout";
    case hal::DrivesError::kSdoProtocol: return "SDO protocol error";
    case hal::DrivesError::kHeartbeatLost: return "heartbeat lost";
    case hal::DrivesError::kDriveFault: return "drive fault";
    case hal::DrivesError::kActivateTimeout: return "activation timeout";
    case hal::DrivesError::kPortError: return "port error";
  }
  return "unknown";
}

}  // namespace

struct CanopenBus::Impl {
  explicit Impl(const CanopenOptions& o) : opt(o), log(o.iface) {
    cycle_ns = static_cast<std::uint64_t>(std::llround(o.dt * 1e9));
    bus.set_monitor(&log);
    for (std::uint8_t j = 0; j < hal::kJointCount; ++j) {
      em::DriveConfig c{};
      c.node = static_cast<std::uint8_t>(j + 1);
      c.joint = j;
      const double rated = o.rated_torque[j];
      c.rated_torque_mnm = static_cast<std::uint32_t>(std::llround(rated * 1000.0));
      drives.push_back(std::make_unique<em::EmulatedDrive>(*nodes_port, io, c));
      rack.add(*drives.back());
    }
    sensor = std::make_unique<em::EmulatedForceSensor>(*nodes_port, io, em::SensorConfig{});
    rack.add(*sensor);
  }

  hal::JointDrivesConfig config() const {
    hal::JointDrivesConfig c{};
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      c.rated_torque_mnm[j] = drives[j]->config().rated_torque_mnm;
      c.increments_per_rad[j] = drives[j]->increments_per_rad();
      c.velocity_units_per_rad_s[j] = drives[j]->increments_per_rad();  // 0x606C in increments/s
    }
    c.cycle_ns = cycle_ns;
    c.torque_object = opt.torque_object;
    return c;
  }

  void fail(const std::string& what) {
    if (error.empty()) error = what;
  }
  void check_facade() {
    if (jd.state() != hal::DrivesState::kError) return;
    char b[200];
    const std::size_t j = jd.error_joint();
    const std::uint8_t node = static_cast<std::uint8_t>(j + 1);
    std::snprintf(b, sizeof b, "CANopen: %s, joint %zu (node %u, last EMCY 0x%04X, SDO abort 0x%08X)",
                  error_name(jd.error()), j + 1, static_cast<unsigned>(node),
                  static_cast<unsigned>(jd.emcy().last(node).code), static_cast<unsigned>(jd.abort_code()));
    fail(b);
  }

  // Steps 1-2 of a cycle at bus time now.
  bool sample(const Measurement& m, Measurement& seen, Vec7& applied) {
    io.m = m;
    if (opt.fault_at && running && static_cast<double>(cycles) * opt.dt >= *opt.fault_at && !fault_injected) {
      drives[static_cast<std::size_t>(opt.fault_joint)]->inject_over_temperature();
      fault_injected = true;
    }
    if (opt.feedback_loss_at && running) {
      const double t = static_cast<double>(cycles) * opt.dt;
      const double end = *opt.feedback_loss_at + opt.feedback_loss_cycles * opt.dt;
      if (!loss_active && t >= *opt.feedback_loss_at && t < end) {
        hal::can::FaultRule r{};
        r.kind = hal::can::FaultKind::kDrop;
        r.id = 0x180u + static_cast<std::uint32_t>(opt.feedback_loss_joint + 1);
        r.nth = 0;  // every one
        (void)bus.add_fault(r);
        loss_active = true;
      } else if (loss_active && t >= end - 1e-12) {
        bus.clear_faults();
        loss_active = false;
      }
    }
    (void)bus.deliver(now);                // RPDOs + SYNC of the previous write
    rack.step(now);                        // sample, TPDOs, apply
    (void)bus.deliver(now + cycle_ns / 10);  // TPDOs to the master and the sensor reader
    applied = io.applied;
    // Force sensor TPDOs (node 8): Fx, Fy in 0x188; Fz, status in 0x288; mN.
    std::array<can::Frame, 32> buf{};
    for (;;) {
      const std::size_t n = sensor_reader->poll(buf);
      for (std::size_t i = 0; i < n; ++i) {
        const can::Frame& f = buf[i];
        if (f.id == 0x188 && f.len >= 8) {
          force[0] = 1e-3 * le32(f, 0);
          force[1] = 1e-3 * le32(f, 4);
          force_fresh |= 1;
        } else if (f.id == 0x288 && f.len >= 5) {
          force[2] = 1e-3 * le32(f, 0);
          force_fresh |= 2;
        }
      }
      if (n < buf.size()) break;
    }
    if (jd.read(now + cycle_ns / 10, fb) != hal::Status::kOk) fail("CANopen: read() refused");
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      seen.q[static_cast<Eigen::Index>(j)] = fb.q[j];
      seen.qd[static_cast<Eigen::Index>(j)] = fb.qd[j];
    }
    seen.tip_force = force;
    seen.joints_fresh = fb.fresh;
    seen.force_fresh = force_fresh == 3;
    if (running) {
      if (fb.fresh != 0x7F) ++stale;
      if (force_fresh != 3) ++stale;
    }
    force_fresh = 0;
    check_facade();
    return error.empty();
  }

  bool write(const Vec7& tau) {
    std::array<double, hal::kJointCount> t{};
    for (std::size_t j = 0; j < hal::kJointCount; ++j) t[j] = tau[static_cast<Eigen::Index>(j)];
    const hal::Status s = jd.write(now + cycle_ns / 5, t);
    if (s == hal::Status::kQueueFull || s == hal::Status::kBusOff || s == hal::Status::kInvalidArgument)
      fail("CANopen: write() failed");
    now += cycle_ns;
    if (running) ++cycles;
    check_facade();
    return error.empty();
  }

  bool run_until(hal::DrivesState st, int max_cycles, const Measurement& m) {
    Measurement seen;
    Vec7 applied;
    for (int i = 0; i < max_cycles && jd.state() != st; ++i) {
      if (!sample(m, seen, applied)) return false;
      if (!write(Vec7::Zero())) return false;
    }
    return jd.state() == st;
  }

  bool bring_up(const Measurement& m) {
    io.m = m;
    for (auto& d : drives) d->power_on(now);
    sensor->power_on(now);
    // The nodes were powered before the master: their boot-up messages are gone when
    // it attaches (docs/hal.md: a boot-up the facade sees starts its heartbeat
    // monitoring before 0x1017 is configured).
    (void)bus.deliver(now);
    std::array<can::Frame, 64> buf{};
    while (master->poll(buf) == buf.size()) {
    }
    while (sensor_reader->poll(buf) == buf.size()) {
    }
    // The sensor is not the facade's: NMT start from the controller's sensor port.
    can::Frame f{};
    if (hal::cia301::encode_nmt(hal::cia301::NmtCommand::kStart, 8, f) != hal::Status::kOk ||
        sensor_reader->send(f) != hal::Status::kOk) {
      fail("CANopen: cannot start the force sensor node");
      return false;
    }
    if (jd.init(*master, config()) != hal::Status::kOk) {
      fail("CANopen: init() refused the configuration");
      return false;
    }
    if (jd.configure(now) != hal::Status::kOk) {
      fail("CANopen: configure() refused");
      return false;
    }
    if (!run_until(hal::DrivesState::kInactive, 2000, m)) {
      check_facade();
      fail("CANopen: the SDO configuration did not finish");
      return false;
    }
    if (jd.activate(now) != hal::Status::kOk) {
      fail("CANopen: activate() refused");
      return false;
    }
    if (!run_until(hal::DrivesState::kActive, 200, m)) {
      check_facade();
      fail("CANopen: the drives did not reach operation enabled");
      return false;
    }
    running = true;
    return true;
  }

  CanopenOptions opt;
  std::uint64_t cycle_ns = 1'000'000;
  can::InprocBus bus;
  can::InprocPort* master = bus.attach();
  can::InprocPort* sensor_reader = bus.attach();
  can::InprocPort* nodes_port = bus.attach();
  MeasurementIo io;
  CandumpLog log;
  std::vector<std::unique_ptr<em::EmulatedDrive>> drives;
  std::unique_ptr<em::EmulatedForceSensor> sensor;
  em::NodeRack rack{*nodes_port};
  hal::JointDrives jd;
  hal::JointFeedback fb{};
  Vec3 force = Vec3::Zero();
  unsigned force_fresh = 0;
  bool loss_active = false;
  std::uint64_t now = 0;
  long cycles = 0;
  long stale = 0;
  bool running = false;
  bool fault_injected = false;
  std::string error;
};

CanopenBus::CanopenBus(const CanopenOptions& opt) : impl_(std::make_unique<Impl>(opt)) {}
CanopenBus::~CanopenBus() = default;
bool CanopenBus::bring_up(const Measurement& m) { return impl_->bring_up(m); }
bool CanopenBus::sample(const Measurement& m, Measurement& seen, Vec7& applied) {
  return impl_->sample(m, seen, applied);
}
bool CanopenBus::write(const Vec7& tau) { return impl_->write(tau); }
void CanopenBus::quick_stop(const std::string& why) {
  (void)impl_->jd.deactivate(impl_->now);
  impl_->fail(why);
}
const std::string& CanopenBus::error() const { return impl_->error; }
const std::string& CanopenBus::log() const { return impl_->log.text; }
long CanopenBus::cycles() const { return impl_->cycles; }

void write_bus_log(const CanopenBus& bus, const std::filesystem::path& dir) {
  const std::filesystem::path file = dir / "bus.log";
  std::ofstream out(file, std::ios::binary);
  out << bus.log();
  out.close();
  if (!out) throw OutputError("cannot write " + file.string());
}

}  // namespace lwrctl::sim
