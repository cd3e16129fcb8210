#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "bus/arm_bus.hpp"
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

// One bus's frames in candump -l lines, appended to a log shared by the buses.
class CandumpLog final : public can::FrameMonitor {
 public:
  CandumpLog(std::string iface, std::string& text, std::size_t& lost, std::size_t max_bytes)
      : iface_(std::move(iface)), text_(&text), lost_(&lost), max_bytes_(max_bytes) {}
  void on_delivered(const can::Frame& f, std::size_t) noexcept override {
    std::array<char, can::kCandumpLineMax> line{};
    std::size_t n = 0;
    if (can::format_candump(f, iface_, line, n) == hal::Status::kOk) {
      if (text_->size() + n > max_bytes_) {  // whole lines only, within the bound
        ++*lost_;
        return;
      }
      try {
        text_->append(line.data(), n);
      } catch (...) {
        ++*lost_;
      }
    } else {
      ++*lost_;
    }
  }

 private:
  std::string iface_;
  std::string* text_;
  std::size_t* lost_;
  std::size_t max_bytes_;
};

}  // namespace

// One CAN bus of the rig: the facade's port, the nodes' port (a NodeRack) and its log.
struct RigBus {
  RigBus(const std::string& iface, std::string& text, std::size_t& lost, std::size_t max_bytes)
      : log(iface, text, lost, max_bytes) {
    bus.set_monitor(&log);
  }
  can::InprocBus bus;
  can::InprocPort* master = bus.attach();
  can::InprocPort* nodes = bus.attach();
  em::NodeRack rack{*nodes};
  CandumpLog log;
};

struct CanopenBus::Impl {
  explicit Impl(const CanopenOptions& o) : opt(o) {
    if (o.buses != 1 && o.buses != 2) throw std::invalid_argument("CANopen: buses must be 1 or 2");
    cycle_ns = static_cast<std::uint64_t>(std::llround(o.dt * 1e9));
    buses.push_back(std::make_unique<RigBus>(o.iface, log_text, log_lost, o.max_log_bytes));
    if (o.buses == 2)
      buses.push_back(std::make_unique<RigBus>(o.iface2, log_text, log_lost, o.max_log_bytes));
    ArmDrives arm;
    arm.rated_torque = o.rated_torque;
    facade = facade_config(arm, BusLayout{o.buses, o.pdo_format}, o.dt, o.torque_object);
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      RigBus& b = *buses[facade.bus[j]];
      drives.push_back(
          std::make_unique<em::EmulatedDrive>(*b.nodes, io, drive_config(facade, arm, j)));
      drives.back()->set_pdo_format(o.pdo_format);
      b.rack.add(*drives.back());
    }
    RigBus& sb = *buses[facade.sensor.bus];
    sensor = std::make_unique<em::EmulatedForceSensor>(*sb.nodes, io, sensor_config(facade));
    sensor->set_pdo_format(o.pdo_format);
    sb.rack.add(*sensor);
  }

  void fail(const std::string& what) {
    if (error.empty()) error = what;
  }
  void check_facade() {
    if (jd.state() == hal::DrivesState::kError) fail("CANopen: " + describe_facade_error(jd));
  }

  void deliver(std::uint64_t at) {
    for (auto& b : buses) (void)b->bus.deliver(at);
  }

  // Steps 1-2 of a cycle at bus time now.
  bool sample(const Measurement& m, Measurement& seen, Vec7& applied) {
    io.m = m;
    if (opt.fault_at && running && static_cast<double>(cycles) * opt.dt >= *opt.fault_at &&
        !fault_injected) {
      drives[static_cast<std::size_t>(opt.fault_joint)]->inject_over_temperature();
      fault_injected = true;
    }
    if (opt.feedback_loss_at && running) {
      const double t = static_cast<double>(cycles) * opt.dt;
      const double end = *opt.feedback_loss_at + opt.feedback_loss_cycles * opt.dt;
      const auto lj = static_cast<std::size_t>(opt.feedback_loss_joint);
      can::InprocBus& lossy = buses[facade.bus[lj]]->bus;
      if (!loss_active && t >= *opt.feedback_loss_at && t < end) {
        hal::can::FaultRule r{};
        r.kind = hal::can::FaultKind::kDrop;
        r.id = 0x180u + facade.node[lj];
        r.nth = 0;  // every one
        (void)lossy.add_fault(r);
        loss_active = true;
      } else if (loss_active && t >= end - 1e-12) {
        lossy.clear_faults();
        loss_active = false;
      }
    }
    deliver(now);                             // RPDOs + SYNC of the previous write
    for (auto& b : buses) b->rack.step(now);  // sample, TPDOs, apply
    deliver(now + cycle_ns / 10);             // TPDOs to the master
    applied = io.applied;
    if (jd.read(now + cycle_ns / 10, fb) != hal::Status::kOk) fail("CANopen: read() refused");
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      seen.q[static_cast<Eigen::Index>(j)] = fb.q[j];
      seen.qd[static_cast<Eigen::Index>(j)] = fb.qd[j];
    }
    seen.tip_force = Vec3(fb.tip_force[0], fb.tip_force[1], fb.tip_force[2]);
    seen.joints_fresh = fb.fresh;
    seen.force_fresh = fb.force_fresh;
    if (running) {
      if (fb.fresh != 0x7F) ++stale;
      if (!fb.force_fresh) ++stale;
    }
    check_facade();
    return error.empty();
  }

  bool write(const Vec7& tau) {
    std::array<double, hal::kJointCount> t{};
    for (std::size_t j = 0; j < hal::kJointCount; ++j) t[j] = tau[static_cast<Eigen::Index>(j)];
    const hal::Status s = jd.write(now + cycle_ns / 5, t);
    if (s == hal::Status::kQueueFull || s == hal::Status::kBusOff ||
        s == hal::Status::kInvalidArgument)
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
    deliver(now);
    std::array<can::Frame, 64> buf{};
    for (auto& b : buses) {
      while (b->master->poll(buf) == buf.size()) {
      }
    }
    std::array<can::Port*, 2> ports{};
    for (std::size_t i = 0; i < buses.size(); ++i) ports[i] = buses[i]->master;
    if (jd.init(std::span<can::Port* const>(ports.data(), buses.size()), facade) !=
        hal::Status::kOk) {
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
  std::string log_text;
  std::size_t log_lost = 0;
  std::vector<std::unique_ptr<RigBus>> buses;
  hal::JointDrivesConfig facade{};
  MeasurementIo io;
  std::vector<std::unique_ptr<em::EmulatedDrive>> drives;
  std::unique_ptr<em::EmulatedForceSensor> sensor;
  hal::JointDrives jd;
  hal::JointFeedback fb{};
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
const std::string& CanopenBus::log() const { return impl_->log_text; }
std::size_t CanopenBus::log_lost() const { return impl_->log_lost; }
long CanopenBus::cycles() const { return impl_->cycles; }

void write_bus_log(const CanopenBus& bus, const std::filesystem::path& dir) {
  const std::filesystem::path file = dir / "bus.log";
  std::ofstream out(file, std::ios::binary);
  out << bus.log();
  out.close();
  if (!out) throw OutputError("cannot write " + file.string());
  if (bus.log_lost() > 0)
    std::fprintf(stderr,
                 "lwrctl-sim: note: %s holds the first %zu bytes; %zu frames after them "
                 "are not logged (kMaxBusLogBytes)\n",
                 file.string().c_str(), bus.log().size(), bus.log_lost());
}

}  // namespace lwrctl::sim
