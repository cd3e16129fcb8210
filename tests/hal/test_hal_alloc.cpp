// Zero heap per cycle: one master cycle of the hal core (SYNC, RPDO encode, bus
// delivery, poll, TPDO decode, heartbeat and EMCY consumers, SDO transfer, CiA 402
// state machines on both sides, candump log line) run many times under the process-wide
// allocation counter of tests/support (lwrctl_test_alloc).
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <new>
#include <string_view>

#include "alloc_counter.hpp"
#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sync.hpp"
#include "lwrctl/hal/cia402/objects.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"
#include "lwrctl/hal/joint_drives.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;
using namespace lwrctl::hal::cia301;

namespace {
struct Rig {
  InprocBus bus;
  InprocPort* master = bus.attach();
  InprocPort* drive = bus.attach();
  SyncProducer sync;
  HeartbeatConsumer hb;
  EmcyConsumer emcy;
  SdoClient sdo;
  cia402::DriveStateMachine dsm;
  PdoMapping rpdo{};
  std::array<Frame, 16> rx{};
  std::uint16_t cw = 0;
  std::uint32_t bad = 0;

  Rig() {
    rpdo.entries[0] = {0x6040, 0, 16};
    rpdo.entries[1] = {0x6071, 0, 16};
    rpdo.count = 2;
    if (sync.configure(1'000'000, 16, 0) != Status::kOk) ++bad;
    if (hb.configure(1, 100'000'000) != Status::kOk) ++bad;
    dsm.on_event(cia402::DriveEvent::kSelfTestDone);
  }

  void cycle(std::uint64_t now) {
    Frame f{};
    if (sync.poll(now, f) && master->send(f) != Status::kOk) ++bad;
    std::int16_t tq = 0;
    (void)cia402::torque_to_per_mille(1.5, 176000, tq);
    cw = cia402::next_controlword(cia402::decode_statusword(dsm.statusword()), cia402::Target::kOperationEnabled, cw);
    const std::array<std::uint64_t, 2> v = {cw, static_cast<std::uint16_t>(tq)};
    if (encode_pdo(rpdo, 0x201, v, f) != Status::kOk || master->send(f) != Status::kOk) ++bad;
    if (!sdo.busy()) {
      if (sdo.start_upload(1, 0x6041, 0, now, 10'000'000, f) != Status::kOk || master->send(f) != Status::kOk) ++bad;
    }
    if (encode_heartbeat(1, NmtState::kOperational, f) != Status::kOk || drive->send(f) != Status::kOk) ++bad;
    Emcy e{};
    e.node = 1;
    e.code = 0x0000;
    if (encode_emcy(e, f) != Status::kOk || drive->send(f) != Status::kOk) ++bad;
    (void)bus.deliver(now);
    // drive side
    const std::size_t nd = drive->poll(rx);
    for (std::size_t i = 0; i < nd; ++i) {
      std::array<std::uint64_t, 2> got{};
      if (decode_pdo(rpdo, 0x201, rx[i], got) == Status::kOk) dsm.on_controlword(static_cast<std::uint16_t>(got[0]));
      if (rx[i].id == 0x601) {  // answer the SDO upload with the statusword
        Frame r{};
        r.id = 0x581;
        r.len = 8;
        r.data = rx[i].data;
        r.data[0] = 0x4B;
        r.data[4] = static_cast<std::uint8_t>(dsm.statusword() & 0xFF);
        r.data[5] = static_cast<std::uint8_t>(dsm.statusword() >> 8);
        r.data[6] = 0;
        r.data[7] = 0;
        if (drive->send(r) != Status::kOk) ++bad;
      }
    }
    (void)bus.deliver(now + 500'000);
    const std::size_t nm = master->poll(rx);
    for (std::size_t i = 0; i < nm; ++i) {
      (void)hb.on_frame(rx[i], now);
      (void)emcy.on_frame(rx[i]);
      Frame abort{};
      if (sdo.on_frame(rx[i], abort) == SdoRx::kProtocolError) ++bad;
      std::array<char, kCandumpLineMax> line{};
      std::size_t n = 0;
      if (format_candump(rx[i], "vcan0", line, n) != Status::kOk) ++bad;
      Frame back{};
      std::string_view iface;
      if (parse_candump(std::string_view(line.data(), n), back, iface) != Status::kOk) ++bad;
    }
    (void)hb.check(now);
    Frame abort{};
    if (sdo.check_timeout(now, abort)) ++bad;
  }
};
}  // namespace

TEST(HalAlloc, MasterCycleIsHeapFree) {
  static Rig rig;  // constructed before counting; big (ports' fixed queues), so static
  rig.cycle(0);    // first cycle outside, like the firmware tests' warm-up
  lwrctl::test::AllocationScope scope;
  for (std::uint64_t k = 1; k <= 2000; ++k) rig.cycle(k * 1'000'000);
  const std::size_t allocations = scope.allocations();
  EXPECT_EQ(allocations, 0u) << lwrctl::test::allocation_counter_mechanism();
  EXPECT_EQ(rig.bad, 0u);
  EXPECT_EQ(rig.dsm.state(), cia402::DriveState::kOperationEnabled);
  EXPECT_EQ(rig.sdo.state(), SdoTransfer::kDone);
  EXPECT_EQ(rig.hb.find(1)->status, HeartbeatStatus::kAlive);
}

TEST(HalAlloc, CounterSeesAnAllocation) {
  lwrctl::test::AllocationScope scope;
  // A direct call of ::operator new (a new-expression could be elided at -O3).
  void* p = ::operator new(16);
  const std::size_t n = scope.allocations();
  ::operator delete(p);
  EXPECT_GE(n, 1u);
}

TEST(HalAlloc, JointDrivesCycleIsHeapFree) {
  // The facade's read/write on a bus without drives: it sends its PDOs and SYNC and
  // polls every cycle (error paths included: heartbeats never arrive).
  static InprocBus bus;
  static JointDrives drives;
  InprocPort* port = bus.attach();
  InprocPort* sink = bus.attach();
  ASSERT_NE(port, nullptr);
  JointDrivesConfig cfg = single_bus();
  cfg.rated_torque_mnm.fill(176000);
  cfg.increments_per_rad.fill(1000.0);
  cfg.velocity_units_per_rad_s.fill(1000.0);
  ASSERT_EQ(drives.init(*port, cfg), Status::kOk);
  ASSERT_EQ(drives.configure(0), Status::kOk);
  std::array<Frame, 64> drain{};
  JointFeedback fb{};
  const std::array<double, kJointCount> tau{};
  lwrctl::test::AllocationScope scope;
  for (std::uint64_t k = 1; k <= 2000; ++k) {
    (void)bus.deliver(k * 1'000'000);
    (void)drives.read(k * 1'000'000, fb);
    (void)drives.write(k * 1'000'000, tau);
    while (sink->poll(drain) == drain.size()) {
    }
  }
  const std::size_t allocations = scope.allocations();
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(drives.state(), DrivesState::kError);  // SDO timed out: no drive answered
  EXPECT_EQ(drives.error(), DrivesError::kSdoTimeout);
}
