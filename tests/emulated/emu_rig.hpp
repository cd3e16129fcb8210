#pragma once
// Shared set-up of the emulated-node tests: a raw CANopen "tool" client on the
// in-process bus, and the full rig (hal JointDrives master + 7 drives + sensor).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/joint_drives.hpp"

namespace emu_test {

namespace hal = lwrctl::hal;
namespace can = lwrctl::hal::can;
namespace c301 = lwrctl::hal::cia301;
namespace c402 = lwrctl::hal::cia402;
namespace em = lwrctl::emulated;

inline constexpr std::uint64_t kMs = 1'000'000;
inline constexpr std::uint32_t kRated = 176'000;  // mN m

// Raw client on its own port: sends, collects what it receives.
struct Tool {
  can::InprocPort* port{nullptr};
  std::vector<can::Frame> rx;
  void send(const can::Frame& f) { ASSERT_EQ(port->send(f), hal::Status::kOk); }
  void drain() {
    std::array<can::Frame, 64> buf{};
    for (;;) {
      const std::size_t n = port->poll(buf);
      for (std::size_t i = 0; i < n; ++i) rx.push_back(buf[i]);
      if (n < buf.size()) break;
    }
  }
  void nmt(c301::NmtCommand c, std::uint8_t node) {
    can::Frame f{};
    ASSERT_EQ(c301::encode_nmt(c, node, f), hal::Status::kOk);
    send(f);
  }
  void sync() {
    can::Frame f{};
    f.id = 0x080;
    send(f);
  }
  std::optional<can::Frame> last(std::uint32_t id) const {
    for (auto it = rx.rbegin(); it != rx.rend(); ++it) {
      if (it->id == id) return *it;
    }
    return std::nullopt;
  }
  std::size_t count(std::uint32_t id) const {
    std::size_t n = 0;
    for (const can::Frame& f : rx) n += f.id == id ? 1u : 0u;
    return n;
  }
};

// Result of one SDO exchange: abort code (0 = success) and the uploaded value.
struct SdoResult {
  bool answered{false};
  std::uint32_t abort{0};
  std::uint32_t value{0};
};

inline std::uint32_t le32(const can::Frame& f, std::size_t at) {
  return static_cast<std::uint32_t>(f.data[at]) | (static_cast<std::uint32_t>(f.data[at + 1]) << 8) |
         (static_cast<std::uint32_t>(f.data[at + 2]) << 16) | (static_cast<std::uint32_t>(f.data[at + 3]) << 24);
}

// One drive (node 3) and the sensor (node 8) on dedicated ports, a tool client.
struct Bench {
  can::InprocBus bus;
  Tool tool{bus.attach(), {}};
  can::InprocPort* drive_port = bus.attach();
  can::InprocPort* sensor_port = bus.attach();
  em::HoldPlant plant;
  em::ConstantForce force;
  em::DriveConfig dcfg = [] {
    em::DriveConfig c{};
    c.node = 3;
    c.joint = 2;
    return c;
  }();
  em::EmulatedDrive drive{*drive_port, plant, dcfg};
  em::EmulatedForceSensor sensor{*sensor_port, force, em::SensorConfig{}};
  std::uint64_t now{0};

  Bench() {
    drive.power_on(now);
    sensor.power_on(now);
    run();
  }
  // Delivers what is pending, lets the nodes react, delivers their answers.
  void run() {
    now += kMs / 4;
    (void)bus.deliver(now);
    drive.step(now);
    sensor.step(now);
    (void)bus.deliver(now);
    tool.drain();
  }
  SdoResult exchange(const can::Frame& req) {
    const std::size_t before = tool.rx.size();
    tool.send(req);
    run();
    SdoResult r{};
    const std::uint32_t resp = 0x580u + (req.id & 0x7Fu);
    for (std::size_t i = before; i < tool.rx.size(); ++i) {
      const can::Frame& f = tool.rx[i];
      if (f.id != resp) continue;
      r.answered = true;
      if (f.data[0] == 0x80) r.abort = le32(f, 4);
      else r.value = le32(f, 4);
    }
    return r;
  }
  SdoResult write(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t v, std::uint8_t size) {
    can::Frame f{};
    EXPECT_EQ(c301::encode_download_request(node, index, sub, v, size, f), hal::Status::kOk);
    return exchange(f);
  }
  SdoResult read(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
    can::Frame f{};
    EXPECT_EQ(c301::encode_upload_request(node, index, sub, f), hal::Status::kOk);
    return exchange(f);
  }
};

// The hal's JointDrives master, 7 drives and the sensor on one node rack (the bus has
// 8 ports), a tool port that sees the traffic.
struct Rig {
  can::InprocBus bus;
  can::InprocPort* master = bus.attach();
  can::InprocPort* nodes_port = bus.attach();
  Tool tool{bus.attach(), {}};
  em::HoldPlant plant;
  em::ConstantForce force;
  std::vector<std::unique_ptr<em::EmulatedDrive>> drives;
  std::unique_ptr<em::EmulatedForceSensor> sensor;
  em::NodeRack rack{*nodes_port};
  hal::JointDrives jd;
  hal::JointFeedback fb{};
  std::array<double, hal::kJointCount> torque{};
  std::uint64_t now{0};

  explicit Rig(hal::TorqueObject t = hal::TorqueObject::kTargetTorquePerMille) : torque_object(t) {
    for (std::uint8_t j = 0; j < hal::kJointCount; ++j) {
      em::DriveConfig c{};
      c.node = static_cast<std::uint8_t>(j + 1);
      c.joint = j;
      c.rated_torque_mnm = kRated;
      c.encoder_increments = 4096u << (j % 3);  // differing resolutions
      c.gear_ratio = 100u + 20u * j;
      drives.push_back(std::make_unique<em::EmulatedDrive>(*nodes_port, plant, c));
      rack.add(*drives.back());
    }
    sensor = std::make_unique<em::EmulatedForceSensor>(*nodes_port, force, em::SensorConfig{});
    rack.add(*sensor);
    for (auto& d : drives) d->power_on(now);
    sensor->power_on(now);
    // The nodes were powered before the master starts: their boot-up messages are gone
    // when it attaches. (A boot-up the facade sees starts its heartbeat monitoring before
    // 0x1017 is configured: see the DISABLED test and the hal patch in docs/hal.md.)
    (void)bus.deliver(now);
    std::array<can::Frame, 64> buf{};
    while (master->poll(buf) == buf.size()) {
    }
    tool.drain();
  }
  // The facade's torque object (the drives follow their RPDO mapping).
  hal::TorqueObject torque_object{hal::TorqueObject::kTargetTorquePerMille};

  hal::JointDrivesConfig config() const {
    // One classic bus with the drives and the sensor (the two-bus FD default: TwoBusRig).
    hal::JointDrivesConfig c = hal::single_bus();
    c.torque_object = torque_object;
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      c.rated_torque_mnm[j] = kRated;
      c.increments_per_rad[j] = drives[j]->increments_per_rad();
      c.velocity_units_per_rad_s[j] = drives[j]->increments_per_rad();  // 0x606C in increments/s
    }
    return c;
  }
  // One control cycle: deliver, read, write (RPDOs then SYNC), the nodes react.
  hal::Status cycle() {
    now += kMs;
    (void)bus.deliver(now);
    EXPECT_EQ(jd.read(now, fb), hal::Status::kOk);
    const hal::Status w = jd.write(now, torque);
    (void)bus.deliver(now + kMs / 4);
    rack.step(now + kMs / 4);
    tool.drain();
    return w;
  }
  bool run_until(hal::DrivesState s, int max_cycles) {
    for (int i = 0; i < max_cycles && jd.state() != s; ++i) (void)cycle();
    return jd.state() == s;
  }
  void bring_up() {
    ASSERT_EQ(jd.init(*master, config()), hal::Status::kOk);
    ASSERT_EQ(jd.configure(now), hal::Status::kOk);
    ASSERT_TRUE(run_until(hal::DrivesState::kInactive, 600)) << static_cast<int>(jd.error()) << " abort 0x"
                                                             << std::hex << jd.abort_code();
    ASSERT_EQ(jd.activate(now), hal::Status::kOk);
    ASSERT_TRUE(run_until(hal::DrivesState::kActive, 40)) << static_cast<int>(jd.error());
  }
};

// The arm's default layout (hal::JointDrivesConfig{}): two CAN FD buses, joints 1-4 on
// bus 0, joints 5-7 and the sensor on bus 1, PDOs and SYNC as FD frames with BRS. Each
// bus records what was delivered on it.
struct TwoBusRig {
  struct Recorder final : can::FrameMonitor {
    std::vector<can::Frame> frames;
    void on_delivered(const can::Frame& f, std::size_t) noexcept override { frames.push_back(f); }
  };
  struct Bus {
    can::InprocBus bus;
    can::InprocPort* master = bus.attach();
    can::InprocPort* nodes_port = bus.attach();
    em::NodeRack rack{*nodes_port};
    Recorder log;
  };
  std::array<Bus, 2> buses;
  em::HoldPlant plant;
  em::ConstantForce force;
  std::vector<std::unique_ptr<em::EmulatedDrive>> drives;
  std::unique_ptr<em::EmulatedForceSensor> sensor;
  hal::JointDrives jd;
  hal::JointFeedback fb{};
  std::array<double, hal::kJointCount> torque{};
  std::uint64_t now{0};
  const hal::JointDrivesConfig layout{};

  explicit TwoBusRig(hal::TorqueObject t = hal::TorqueObject::kTargetTorqueFine) : torque_object(t) {
    for (Bus& b : buses) b.bus.set_monitor(&b.log);
    for (std::uint8_t j = 0; j < hal::kJointCount; ++j) {
      em::DriveConfig c{};
      c.node = layout.node[j];
      c.joint = j;
      c.rated_torque_mnm = kRated;
      Bus& b = buses[layout.bus[j]];
      drives.push_back(std::make_unique<em::EmulatedDrive>(*b.nodes_port, plant, c));
      drives.back()->set_pdo_format(layout.pdo_format);
      b.rack.add(*drives.back());
    }
    em::SensorConfig sc{};
    sc.node = layout.sensor.node;
    Bus& sb = buses[layout.sensor.bus];
    sensor = std::make_unique<em::EmulatedForceSensor>(*sb.nodes_port, force, sc);
    sensor->set_pdo_format(layout.pdo_format);
    sb.rack.add(*sensor);
    for (auto& d : drives) d->power_on(now);
    sensor->power_on(now);
    deliver(now);
    std::array<can::Frame, 64> buf{};
    for (Bus& b : buses) {
      while (b.master->poll(buf) == buf.size()) {
      }
    }
  }
  hal::TorqueObject torque_object;

  hal::JointDrivesConfig config() const {
    hal::JointDrivesConfig c = layout;
    c.torque_object = torque_object;
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      c.rated_torque_mnm[j] = kRated;
      c.increments_per_rad[j] = drives[j]->increments_per_rad();
      c.velocity_units_per_rad_s[j] = drives[j]->increments_per_rad();
    }
    return c;
  }
  void deliver(std::uint64_t at) {
    for (Bus& b : buses) (void)b.bus.deliver(at);
  }
  hal::Status cycle() {
    now += kMs;
    deliver(now);
    EXPECT_EQ(jd.read(now, fb), hal::Status::kOk);
    const hal::Status w = jd.write(now, torque);
    deliver(now + kMs / 4);
    for (Bus& b : buses) b.rack.step(now + kMs / 4);
    return w;
  }
  bool run_until(hal::DrivesState s, int max_cycles) {
    for (int i = 0; i < max_cycles && jd.state() != s; ++i) (void)cycle();
    return jd.state() == s;
  }
  void bring_up() {
    can::Port* const ports[] = {buses[0].master, buses[1].master};
    ASSERT_EQ(jd.init(std::span<can::Port* const>(ports), config()), hal::Status::kOk);
    ASSERT_EQ(jd.configure(now), hal::Status::kOk);
    ASSERT_TRUE(run_until(hal::DrivesState::kInactive, 600)) << static_cast<int>(jd.error());
    ASSERT_EQ(jd.activate(now), hal::Status::kOk);
    ASSERT_TRUE(run_until(hal::DrivesState::kActive, 40)) << static_cast<int>(jd.error());
  }
};

}  // namespace emu_test
