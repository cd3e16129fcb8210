// Conformance of the emulated nodes with CiA 301 / CiA 402 where an independent check
// against CANopenNode found them differing (issue 20, item 5): TPDO transmission type 0,
// the transmission type of a valid PDO, the CiA 402 automatic transitions without SYNC,
// time-driven heartbeats of the plant's served nodes on a quiet bus.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <vector>

#include "emu_rig.hpp"
#include "lwrctl/emulated/bus_server.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"

using namespace emu_test;
using c402::DriveState;

namespace {

std::uint16_t le16(const can::Frame& f) {
  return static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
}

// The frames of `id` the tool received from index `from` on.
std::vector<can::Frame> frames_since(const Tool& t, std::size_t from, std::uint32_t id) {
  std::vector<can::Frame> out;
  for (std::size_t i = from; i < t.rx.size(); ++i)
    if (t.rx[i].id == id) out.push_back(t.rx[i]);
  return out;
}

// n SYNCs, one per run(); the frames of `id` they produced.
std::vector<can::Frame> syncs(Bench& b, int n, std::uint32_t id) {
  const std::size_t from = b.tool.rx.size();
  for (int i = 0; i < n; ++i) {
    b.tool.sync();
    b.run();
  }
  return frames_since(b.tool, from, id);
}

void enable_in_pre_operational(Bench& b) {
  ASSERT_EQ(b.write(3, 0x6060, 0, 10, 1).abort, 0u);
  for (const std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}})
    ASSERT_EQ(b.write(3, 0x6040, 0, cw, 2).abort, 0u);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
}

}  // namespace

// CiA 301 §7.2.2.2 / Table 71 (0x1800 sub 2): type 0 is "synchronous (acyclic)": the
// TPDO goes out at a SYNC only after an event, here a change of the mapped data (the
// first SYNC in operational sends: the consumer has no value yet). Type 1 (the sensor's
// TPDO1) still goes out at every SYNC.
TEST(Conformance, TpdoType0OnlyAtASyncAfterAnEvent) {
  Bench b;
  // TPDO1 of the drive (statusword) to type 0 by the standard sequence.
  ASSERT_EQ(b.write(3, 0x1800, 1, 0xC0000183, 4).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1800, 2, 0, 1).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1800, 1, 0x40000183, 4).abort, 0u);
  b.tool.nmt(c301::NmtCommand::kStart, 0);
  b.run();
  const std::size_t from = b.tool.rx.size();
  std::vector<can::Frame> t = syncs(b, 5, 0x183);
  ASSERT_EQ(t.size(), 1u) << "unchanged data: one TPDO in 5 SYNCs";
  EXPECT_EQ(t[0].len, 2);
  EXPECT_EQ(c402::decode_statusword(le16(t[0])), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(frames_since(b.tool, from, 0x188).size(), 5u);  // type 1: every SYNC
  // An event: the statusword changes (shutdown -> ready to switch on).
  ASSERT_EQ(b.write(3, 0x6040, 0, 0x06, 2).abort, 0u);
  t = syncs(b, 5, 0x183);
  ASSERT_EQ(t.size(), 1u) << "one change: one TPDO in 5 SYNCs";
  EXPECT_EQ(c402::decode_statusword(le16(t[0])), DriveState::kReadyToSwitchOn);
  EXPECT_EQ(le16(t[0]), b.drive.value(0x6041, 0));
}

// CiA 301 §7.5.2.35 / .37: while a PDO is valid only the COB-ID's bits 0-29 are
// frozen (and the inhibit time, which these nodes do not have); the transmission type
// may be written (CANopenNode accepts it). It takes effect at the next SYNC.
TEST(Conformance, TransmissionTypeOfAValidPdoIsWritable) {
  Bench b;
  ASSERT_EQ(b.drive.value(0x1800, 1) & 0x80000000, 0);  // valid
  EXPECT_EQ(b.write(3, 0x1800, 2, 2, 1).abort, 0u);
  EXPECT_EQ(b.read(3, 0x1800, 2).value, 2u);
  EXPECT_EQ(b.write(3, 0x1400, 2, 0, 1).abort, 0u);  // RPDO1 too
  EXPECT_EQ(b.read(3, 0x1400, 2).value, 0u);
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  EXPECT_EQ(syncs(b, 6, 0x183).size(), 3u);  // type 2: every second SYNC
}

// CiA 402-2 §6.3: quick stop active -> switch on disabled (transition 12, option codes
// 1..4) and fault reaction active -> fault (14) are the drive's own, after its reaction;
// they need no SYNC and happen in any NMT state. The bench never sends a SYNC here.
TEST(Conformance, QuickStopCompletesWithoutSyncInPreOperational) {
  Bench b;
  enable_in_pre_operational(b);
  ASSERT_EQ(b.write(3, 0x6040, 0, 0x02, 2).abort, 0u);
  b.run();
  const SdoResult sw = b.read(3, 0x6041, 0);
  EXPECT_EQ(c402::decode_statusword(static_cast<std::uint16_t>(sw.value)),
            DriveState::kSwitchOnDisabled)
      << std::hex << "statusword 0x" << sw.value;
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(b.drive.syncs_seen(), 0u);
}

TEST(Conformance, FaultReactionCompletesWithoutSyncInPreOperationalAndStopped) {
  for (const bool stopped : {false, true}) {
    Bench b;
    enable_in_pre_operational(b);
    if (stopped) {
      b.tool.nmt(c301::NmtCommand::kStop, 3);
      b.run();
      ASSERT_EQ(b.drive.nmt(), c301::NmtState::kStopped);
      b.drive.inject_over_temperature();
    } else {
      ASSERT_EQ(b.write(3, 0x2002, 0, 0x4310, 2).abort, 0u);  // fault by SDO
    }
    b.run();
    EXPECT_EQ(b.drive.state(), DriveState::kFault) << (stopped ? "stopped" : "pre-operational");
    EXPECT_EQ(c402::decode_statusword(static_cast<std::uint16_t>(b.drive.value(0x6041, 0))),
              DriveState::kFault)
        << std::hex << "statusword 0x" << b.drive.value(0x6041, 0);
    EXPECT_EQ(b.drive.applied_torque(), 0.0);
  }
}

// Quick stop option codes 5..8 stay in quick stop active (transition 16 allowed).
TEST(Conformance, QuickStopOption6StaysActive) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x605A, 0, 6, 2).abort, 0u);
  enable_in_pre_operational(b);
  ASSERT_EQ(b.write(3, 0x6040, 0, 0x02, 2).abort, 0u);
  for (int i = 0; i < 8; ++i) b.run();
  EXPECT_EQ(b.drive.state(), DriveState::kQuickStopActive);
  EXPECT_EQ(b.drive.value(0x6041, 0) & 0x6F, 0x07);
}

// ------------------------------------------------------------------ served nodes (plant)
namespace {
// The arm's two buses as `lwrctl-sim plant` serves them: node 1 (a drive) on bus 0,
// node 8 (the sensor) on bus 1, a tool on each bus in the controller's place. The clock
// is simulated: wait() lets the time pass and delivers what was sent.
struct ServedBuses : em::BusServer::Clock {
  struct Recorder final : can::FrameMonitor {
    std::vector<can::Frame> frames;
    void on_delivered(const can::Frame& f, std::size_t) noexcept override { frames.push_back(f); }
  };
  std::array<can::InprocBus, 2> bus;
  std::array<Recorder, 2> log;
  std::array<can::InprocPort*, 2> node_port{bus[0].attach(), bus[1].attach()};
  std::array<Tool, 2> tool{Tool{bus[0].attach(), {}}, Tool{bus[1].attach(), {}}};
  em::HoldPlant plant;
  em::ConstantForce force;
  em::EmulatedDrive drive{*node_port[0], plant, em::DriveConfig{}};          // node 1
  em::EmulatedForceSensor sensor{*node_port[1], force, em::SensorConfig{}};  // node 8
  em::BusServer server;
  std::uint64_t t{0};

  ServedBuses() {
    for (std::size_t b = 0; b < 2; ++b) {
      bus[b].set_monitor(&log[b]);
      server.add_bus(*node_port[b]);
    }
    server.add(0, drive);
    server.add(1, sensor);
    drive.power_on(t);
    sensor.power_on(t);
  }
  bool wait(std::uint64_t timeout_ns) override {
    t += timeout_ns;
    for (can::InprocBus& b : bus) (void)b.deliver(t);
    for (Tool& x : tool) x.drain();
    return node_port[0]->rx_pending() + node_port[1]->rx_pending() > 0;
  }
  std::uint64_t now_ns() override { return t; }
  // The loop of the plant for `ns` of time, 5 ms per wait, no SYNC limit.
  void serve_for(std::uint64_t ns) {
    const std::uint64_t end = t + ns;
    while (t < end) (void)server.step(*this, std::numeric_limits<long>::max(), 5 * kMs);
  }
};
}  // namespace

// The finding: with 0x1017 = 100 ms on nodes 1 and 8 and no controller frames, no
// heartbeat for 2 s (CANopenNode's consumer: 0x8130 heartbeat timeout). The producer is
// time-driven: 20 heartbeats each in 2 s, none more than 100 ms + one 5 ms wait apart.
TEST(Conformance, HeartbeatsOnAQuietBus) {
  ServedBuses s;
  for (std::size_t b = 0; b < 2; ++b) {
    const std::uint8_t node = b == 0 ? 1 : 8;
    can::Frame f{};
    ASSERT_EQ(c301::encode_download_request(node, 0x1017, 0, 100, 2, f), hal::Status::kOk);
    s.tool[b].send(f);
  }
  s.serve_for(10 * kMs);
  ASSERT_EQ(s.drive.value(0x1017, 0), 100);
  ASSERT_EQ(s.sensor.value(0x1017, 0), 100);
  const std::uint64_t quiet_from = s.t;
  for (ServedBuses::Recorder& r : s.log) r.frames.clear();
  s.serve_for(2000 * kMs);
  for (std::size_t b = 0; b < 2; ++b) {
    const std::uint32_t id = b == 0 ? 0x701 : 0x708;
    std::vector<std::uint64_t> at;
    for (const can::Frame& f : s.log[b].frames) {
      EXPECT_EQ(f.id, id) << "bus " << b << ": only heartbeats on a quiet bus";
      if (f.id != id) continue;
      EXPECT_EQ(f.len, 1);
      EXPECT_EQ(f.data[0], 0x7F);  // pre-operational
      at.push_back(f.timestamp_ns);
    }
    EXPECT_GE(at.size(), 19u) << "node " << (b == 0 ? 1 : 8);
    EXPECT_LE(at.size(), 21u);
    if (at.empty()) continue;
    EXPECT_LE(at.front() - quiet_from, 105 * kMs);
    for (std::size_t i = 1; i < at.size(); ++i) {
      EXPECT_GE(at[i] - at[i - 1], 95 * kMs) << i;
      EXPECT_LE(at[i] - at[i - 1], 105 * kMs) << i;
    }
  }
}

// With a quick-stop ramp the drive stays in quick stop active (0x0217) for the ramp's
// time, then switch on disabled: time alone moves it (pre-operational, no SYNC).
TEST(Conformance, QuickStopRampTakesItsTime) {
  Bench b;
  // A drive on its own port with a 10 ms ramp (the bench's drive has none).
  can::InprocPort* port = b.bus.attach();
  em::DriveConfig c{};
  c.node = 5;
  c.joint = 4;
  c.quick_stop_ramp_ns = 10 * kMs;
  em::EmulatedDrive d{*port, b.plant, c};
  d.power_on(b.now);
  auto run = [&] {
    b.run();
    d.step(b.now);
  };
  auto sdo = [&](std::uint16_t index, std::uint32_t v, std::uint8_t size) {
    can::Frame f{};
    ASSERT_EQ(c301::encode_download_request(5, index, 0, v, size, f), hal::Status::kOk);
    b.tool.send(f);
    run();
  };
  sdo(0x6060, 10, 1);
  for (const std::uint32_t cw : {0x06u, 0x07u, 0x0Fu}) sdo(0x6040, cw, 2);
  ASSERT_EQ(d.state(), DriveState::kOperationEnabled);
  sdo(0x6040, 0x02, 2);
  const std::uint64_t t0 = b.now;
  while (b.now < t0 + 9 * kMs) {
    run();
    ASSERT_EQ(d.state(), DriveState::kQuickStopActive) << (b.now - t0) / 1000 << " us";
    ASSERT_EQ(d.value(0x6041, 0), 0x0217);
  }
  while (b.now < t0 + 11 * kMs) run();
  EXPECT_EQ(d.state(), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(c402::decode_statusword(static_cast<std::uint16_t>(d.value(0x6041, 0))),
            DriveState::kSwitchOnDisabled);
  EXPECT_EQ(d.syncs_seen(), 0u);
  EXPECT_EQ(d.applied_torque(), 0.0);
}
