// The joint-drives facade against 7 emulated CiA 402 drives on the in-process bus:
// configuration by SDO, activation, torque cycle with scaled feedback, deactivation,
// and the failure paths (drive fault, heartbeat loss, SDO abort, bad torque); with
// both torque objects (0x6071 per mille, 0x2071 in 0.1 mN m).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <span>

#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sync.hpp"
#include "lwrctl/hal/cia402/objects.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"
#include "lwrctl/hal/joint_drives.hpp"

using namespace lwrctl::hal;
using lwrctl::hal::can::Frame;
namespace c301 = lwrctl::hal::cia301;
namespace c402 = lwrctl::hal::cia402;

namespace {
constexpr std::uint64_t kMs = 1'000'000;
constexpr std::uint32_t kRated = 176000;
constexpr double kIncPerRad = 100000.0;
constexpr double kVelPerRadS = 1000.0;

std::uint32_t key(std::uint16_t index, std::uint8_t sub) {
  return (std::uint32_t{index} << 8) | sub;
}

// One emulated drive: NMT, an SDO server that stores every expedited download, RPDO1
// / TPDO1 / TPDO2 by the mapping the facade wrote (0x1600 / 0x1A00 / 0x1A01), heartbeat
// producer, the CiA 402 device control.
struct EmulatedDrive {
  std::uint8_t node{0};
  c301::NmtState nmt{c301::NmtState::kPreOperational};
  c402::DriveStateMachine dsm{};
  std::map<std::uint32_t, std::uint32_t> od{};
  std::uint32_t refuse_key{0};  // SDO download of this object is aborted
  std::uint32_t refuse_code{0};
  std::uint32_t device_type{0x00020192};  // 0x1000: CiA 402 servo drive
  bool silent{false};
  std::uint16_t cw{0};
  std::int64_t target{0};         // raw target torque of the last RPDO1 (per mille or 0.1 mN m)
  std::uint16_t target_index{0};  // the object that carried it: 0x6071 or 0x2071
  std::size_t rpdo_len{0};
  std::int32_t position{0};
  std::int32_t velocity{0};
  std::uint64_t next_heartbeat{0};
  std::uint32_t rpdos{0};
};

// The mapping the facade wrote: sub 0 = count, subs 1..n = entries.
c301::PdoMapping mapping_of(const EmulatedDrive& e, std::uint16_t map_index) {
  c301::PdoMapping m{};
  const auto it = e.od.find(key(map_index, 0));
  if (it == e.od.end()) return m;
  m.count = static_cast<std::uint8_t>(it->second);
  for (std::uint8_t s = 1; s <= m.count && s <= c301::kMaxPdoEntries; ++s) {
    const auto w = e.od.find(key(map_index, s));
    if (w != e.od.end()) m.entries[s - 1u] = c301::mapping_entry(w->second);
  }
  return m;
}

struct DriveNet {
  can::Port* port{nullptr};
  std::array<EmulatedDrive, kJointCount> d{};
  std::array<Frame, 64> rx{};

  void send(const Frame& f) { ASSERT_EQ(port->send(f), Status::kOk); }

  void step(std::uint64_t now) {
    const std::size_t n = port->poll(rx);
    for (std::size_t i = 0; i < n; ++i) on_frame(rx[i]);
    for (EmulatedDrive& e : d) {
      const auto hb_ms = e.od.count(key(0x1017, 0)) ? e.od[key(0x1017, 0)] : 0u;
      if (!e.silent && hb_ms > 0 && now >= e.next_heartbeat) {
        Frame f{};
        ASSERT_EQ(c301::encode_heartbeat(e.node, e.nmt, f), Status::kOk);
        send(f);
        e.next_heartbeat = now + hb_ms * kMs;
      }
    }
  }

  void on_frame(const Frame& f) {
    c301::NmtCommand cmd{};
    std::uint8_t target_node = 0;
    if (c301::decode_nmt(f, cmd, target_node) == Status::kOk) {
      for (EmulatedDrive& e : d) {
        if (target_node != 0 && target_node != e.node) continue;
        if (cmd == c301::NmtCommand::kStart) e.nmt = c301::NmtState::kOperational;
        if (cmd == c301::NmtCommand::kEnterPreOperational) e.nmt = c301::NmtState::kPreOperational;
        if (cmd == c301::NmtCommand::kStop) e.nmt = c301::NmtState::kStopped;
      }
      return;
    }
    std::uint8_t counter = 0;
    if (c301::decode_sync(f, counter) == Status::kOk) {
      for (EmulatedDrive& e : d) on_sync(e);
      return;
    }
    for (EmulatedDrive& e : d) {
      if (f.id == 0x600u + e.node) on_sdo(e, f);
      if (f.id == 0x200u + e.node && e.nmt == c301::NmtState::kOperational) {
        const c301::PdoMapping m = mapping_of(e, 0x1600);
        std::array<std::uint64_t, c301::kMaxPdoEntries> v{};
        // The frame's length must be the mapping's (decode_pdo: kTooShort / kTooLong).
        ASSERT_EQ(c301::decode_pdo(m, 0x200u + e.node, f, v), Status::kOk);
        for (std::size_t i = 0; i < m.count; ++i) {
          const c301::PdoEntry& en = m.entries[i];
          if (en.index == 0x6040) e.cw = static_cast<std::uint16_t>(v[i]);
          if (en.index == 0x6071 || en.index == 0x2071) {
            e.target = c301::sign_extend(v[i], en.bits);
            e.target_index = en.index;
          }
        }
        e.rpdo_len = f.len;
        ++e.rpdos;
      }
    }
  }

  void on_sdo(EmulatedDrive& e, const Frame& f) {
    const auto index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
    const std::uint8_t sub = f.data[3];
    Frame r{};
    r.id = 0x580u + e.node;
    r.len = 8;
    r.data = f.data;
    if ((f.data[0] & 0xE3) == 0x23) {  // expedited download with size
      if (key(index, sub) == e.refuse_key) {
        r.data[0] = 0x80;
        for (std::size_t i = 0; i < 4; ++i)
          r.data[4 + i] = static_cast<std::uint8_t>(e.refuse_code >> (8 * i));
      } else {
        std::uint32_t v = 0;
        for (std::size_t i = 0; i < 4; ++i) v |= std::uint32_t{f.data[4 + i]} << (8 * i);
        e.od[key(index, sub)] = v;
        r.data[0] = 0x60;
        for (std::size_t i = 4; i < 8; ++i) r.data[i] = 0;
      }
      send(r);
    } else if (f.data[0] == 0x40 && index == 0x1000 && sub == 0) {  // upload: device type
      r.data[0] = 0x43;  // expedited, size indicated, 4 bytes
      for (std::size_t i = 0; i < 4; ++i)
        r.data[4 + i] = static_cast<std::uint8_t>(e.device_type >> (8 * i));
      send(r);
    }
  }

  void on_sync(EmulatedDrive& e) {
    if (e.nmt != c301::NmtState::kOperational) return;
    e.dsm.on_controlword(e.cw);
    const bool enabled = e.dsm.state() == c402::DriveState::kOperationEnabled;
    double applied = 0.0;  // N m
    if (enabled && e.target_index == 0x6071) {
      applied = c402::per_mille_to_torque(static_cast<std::int16_t>(e.target), kRated);
    } else if (enabled && e.target_index == 0x2071) {
      applied = c402::fine_to_torque(static_cast<std::int32_t>(e.target));
    }
    std::int16_t pm = 0;
    std::int32_t fine = 0;
    (void)c402::torque_to_per_mille(applied, kRated, pm);  // saturated, as a drive reports it
    (void)c402::torque_to_fine(applied, fine);
    e.position += 10 * e.node;
    e.velocity = 500 * e.node;
    for (const std::uint16_t map : {std::uint16_t{0x1A00}, std::uint16_t{0x1A01}}) {
      const c301::PdoMapping m = mapping_of(e, map);
      if (m.count == 0) continue;
      std::array<std::uint64_t, c301::kMaxPdoEntries> v{};
      for (std::size_t i = 0; i < m.count; ++i) {
        switch (m.entries[i].index) {
          case 0x6041:
            v[i] = e.dsm.statusword();
            break;
          case 0x6064:
            v[i] = static_cast<std::uint32_t>(e.position);
            break;
          case 0x606C:
            v[i] = static_cast<std::uint32_t>(e.velocity);
            break;
          case 0x6077:
            v[i] = static_cast<std::uint16_t>(pm);
            break;
          case 0x2077:
            v[i] = static_cast<std::uint32_t>(fine);
            break;
          default:
            FAIL() << "unexpected TPDO object 0x" << std::hex << m.entries[i].index;
        }
      }
      Frame f{};
      const std::uint32_t cob = (map == 0x1A00 ? 0x180u : 0x280u) + e.node;
      ASSERT_EQ(c301::encode_pdo(m, cob, std::span<const std::uint64_t>(v.data(), m.count), f),
                Status::kOk);
      send(f);
    }
  }
};

struct Rig {
  can::InprocBus bus;
  can::InprocPort* master = bus.attach();
  DriveNet net;
  JointDrives drives;
  JointFeedback fb{};
  std::uint64_t now{0};
  std::array<double, kJointCount> torque{};

  explicit Rig(bool self_test_done = true) {
    net.port = bus.attach();
    for (std::size_t j = 0; j < kJointCount; ++j) {
      net.d[j].node = static_cast<std::uint8_t>(j + 1);
      if (self_test_done) net.d[j].dsm.on_event(c402::DriveEvent::kSelfTestDone);
    }
  }
  // One classic bus, no force sensor: this rig has only the drives.
  static JointDrivesConfig config(TorqueObject t = TorqueObject::kTargetTorquePerMille) {
    JointDrivesConfig c = single_bus();
    c.sensor.node = 0;
    c.torque_object = t;
    c.rated_torque_mnm.fill(kRated);
    c.increments_per_rad.fill(kIncPerRad);
    c.velocity_units_per_rad_s.fill(kVelPerRadS);
    return c;
  }
  // One control cycle: read, write, the drives react.
  Status cycle() {
    now += kMs;
    (void)bus.deliver(now);
    const Status r = drives.read(now, fb);
    EXPECT_EQ(r, Status::kOk);
    const Status w = drives.write(now, torque);
    (void)bus.deliver(now + kMs / 4);
    net.step(now + kMs / 4);
    return w;
  }
  bool run_until(DrivesState s, int max_cycles) {
    for (int i = 0; i < max_cycles && drives.state() != s; ++i) (void)cycle();
    return drives.state() == s;
  }
  void bring_up(TorqueObject t = TorqueObject::kTargetTorquePerMille) {
    ASSERT_EQ(drives.init(*master, config(t)), Status::kOk);
    ASSERT_EQ(drives.configure(now), Status::kOk);
    ASSERT_TRUE(run_until(DrivesState::kInactive, 400)) << static_cast<int>(drives.error());
    ASSERT_EQ(drives.activate(now), Status::kOk);
    ASSERT_TRUE(run_until(DrivesState::kActive, 20)) << static_cast<int>(drives.error());
  }
};
}  // namespace

TEST(JointDrives, InitRejectsBadConfigs) {
  can::InprocBus bus;
  JointDrives jd;
  JointDrivesConfig c = Rig::config();
  EXPECT_EQ(jd.init(*bus.attach(), c), Status::kOk);
  can::InprocPort* p = bus.attach();
  c.node[3] = c.node[2];
  EXPECT_EQ(jd.init(*p, c), Status::kInvalidArgument);
  c = Rig::config();
  c.node[0] = 0;
  EXPECT_EQ(jd.init(*p, c), Status::kInvalidArgument);
  c = Rig::config();
  c.rated_torque_mnm[6] = 0;
  EXPECT_EQ(jd.init(*p, c), Status::kInvalidArgument);
  c = Rig::config();
  c.increments_per_rad[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(jd.init(*p, c), Status::kInvalidArgument);
  c = Rig::config();
  c.cycle_ns = 0;
  EXPECT_EQ(jd.init(*p, c), Status::kInvalidArgument);
  EXPECT_EQ(jd.state(), DrivesState::kUnconfigured);
  EXPECT_EQ(jd.activate(0), Status::kBadCommand);
}

TEST(JointDrives, ConfiguresEveryDriveBySdo) {
  Rig r;
  ASSERT_EQ(r.drives.init(*r.master, Rig::config()), Status::kOk);
  EXPECT_EQ(r.drives.activate(0), Status::kBadCommand);  // not configured yet
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  EXPECT_EQ(r.drives.config_steps_total(), kJointCount * 24u);  // 0x1000 read + 23 writes
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 400));
  for (const EmulatedDrive& e : r.net.d) {
    EXPECT_EQ(e.nmt, c301::NmtState::kOperational);
    EXPECT_EQ(e.od.at(key(0x6060, 0)), 10u);              // cyclic synchronous torque
    EXPECT_EQ(e.od.at(key(0x1400, 1)), 0x200u + e.node);  // RPDO1 valid
    EXPECT_EQ(e.od.at(key(0x1600, 0)), 2u);
    EXPECT_EQ(e.od.at(key(0x1600, 1)), 0x60400010u);
    EXPECT_EQ(e.od.at(key(0x1600, 2)), 0x60710010u);
    EXPECT_EQ(e.od.at(key(0x1800, 1)), 0x40000180u + e.node);
    EXPECT_EQ(e.od.at(key(0x1A00, 0)), 3u);
    EXPECT_EQ(e.od.at(key(0x1A01, 1)), 0x606C0020u);
    EXPECT_EQ(e.od.at(key(0x1801, 2)), 1u);
    EXPECT_EQ(e.od.at(key(0x1017, 0)), 20u);
    EXPECT_EQ(e.dsm.state(), c402::DriveState::kSwitchOnDisabled);
  }
}

TEST(JointDrives, ActivatesAndRunsTorqueWithScaledFeedback) {
  Rig r(false);  // drives still in self test: activation waits for them
  ASSERT_EQ(r.drives.init(*r.master, Rig::config()), Status::kOk);
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 400));
  ASSERT_EQ(r.drives.activate(r.now), Status::kOk);
  for (int i = 0; i < 3; ++i) (void)r.cycle();
  EXPECT_EQ(r.drives.state(), DrivesState::kActivating);
  for (EmulatedDrive& e : r.net.d) e.dsm.on_event(c402::DriveEvent::kSelfTestDone);
  ASSERT_TRUE(r.run_until(DrivesState::kActive, 20));
  for (std::size_t j = 0; j < kJointCount; ++j)
    r.torque[j] = 1.76 * static_cast<double>(j + 1);  // (j+1)% of rated
  for (int i = 0; i < 3; ++i) ASSERT_EQ(r.cycle(), Status::kOk);
  (void)r.bus.deliver(r.now + kMs / 2);  // the TPDOs the drives sent after this cycle's SYNC
  ASSERT_EQ(r.drives.read(r.now + kMs / 2, r.fb), Status::kOk);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const EmulatedDrive& e = r.net.d[j];
    EXPECT_EQ(e.target, static_cast<std::int16_t>(10 * (j + 1)));  // per mille
    EXPECT_EQ(e.dsm.state(), c402::DriveState::kOperationEnabled);
    EXPECT_NEAR(r.fb.tau[j], r.torque[j], 1e-9);
    EXPECT_DOUBLE_EQ(r.fb.q[j], e.position / kIncPerRad);
    EXPECT_DOUBLE_EQ(r.fb.qd[j], e.velocity / kVelPerRadS);
    EXPECT_EQ(r.fb.drive[j], c402::DriveState::kOperationEnabled);
  }
  EXPECT_EQ(r.fb.fresh, 0x7F);
  // deactivate: controlled walk back to switch on disabled
  ASSERT_EQ(r.drives.deactivate(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 20));
  for (const EmulatedDrive& e : r.net.d) {
    EXPECT_EQ(e.dsm.state(), c402::DriveState::kSwitchOnDisabled);
    EXPECT_EQ(e.target, 0);
  }
}

TEST(JointDrives, DriveFaultWhileActiveIsAnErrorWithZeroTorque) {
  Rig r;
  r.bring_up();
  r.torque.fill(5.0);
  (void)r.cycle();
  r.net.d[4].dsm.on_event(c402::DriveEvent::kFault);
  for (int i = 0; i < 3; ++i) (void)r.cycle();
  EXPECT_EQ(r.drives.state(), DrivesState::kError);
  EXPECT_EQ(r.drives.error(), DrivesError::kDriveFault);
  EXPECT_EQ(r.drives.error_joint(), 4u);
  for (const EmulatedDrive& e : r.net.d) EXPECT_EQ(e.target, 0);
  // recover: deactivate resets the fault (CiA 402 transition 15) back to inactive
  r.net.d[4].dsm.on_event(c402::DriveEvent::kFaultReactionDone);
  ASSERT_EQ(r.drives.deactivate(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 20));
  EXPECT_EQ(r.net.d[4].dsm.state(), c402::DriveState::kSwitchOnDisabled);
}

TEST(JointDrives, HeartbeatLossIsAnError) {
  Rig r;
  r.bring_up();
  r.net.d[2].silent = true;
  ASSERT_TRUE(r.run_until(DrivesState::kError, 200));
  EXPECT_EQ(r.drives.error(), DrivesError::kHeartbeatLost);
  EXPECT_EQ(r.drives.error_joint(), 2u);
}

TEST(JointDrives, SdoAbortDuringConfigurationNamesJointAndCode) {
  Rig r;
  r.net.d[5].refuse_key = key(0x1A00, 2);
  r.net.d[5].refuse_code = 0x06040041;  // object cannot be mapped
  ASSERT_EQ(r.drives.init(*r.master, Rig::config()), Status::kOk);
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kError, 400));
  EXPECT_EQ(r.drives.error(), DrivesError::kSdoAbort);
  EXPECT_EQ(r.drives.error_joint(), 5u);
  EXPECT_EQ(r.drives.abort_code(), 0x06040041u);
  EXPECT_STREQ(c301::sdo_abort_name(r.drives.abort_code()), "Object cannot be mapped to the PDO");
  EXPECT_EQ(r.net.d[5].nmt, c301::NmtState::kPreOperational);  // never started
}

// Table-driven: a refused configuration write reports its object and the value written
// (config_failure()), the abort code and its name; a wrong device the value it returned
// and the one expected under the mask. The error message of the programs is built from these.
TEST(JointDrives, ConfigurationFailureNamesObjectValueAndAbort) {
  struct Row {
    std::size_t joint;
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t code;
    std::uint32_t value;  // what the facade writes there (per mille mapping, 20 ms heartbeat)
    const char* name;
  };
  const Row rows[] = {
      {0, 0x6060, 0, 0x06090030, 10, "Invalid value for parameter (download only)"},
      {5, 0x1A00, 2, 0x06040041, 0x60640020, "Object cannot be mapped to the PDO"},
      {6, 0x1017, 0, 0x06090031, 20, "Value of parameter written too high (download only)"},
      {3, 0x1400, 1, 0x08000022, 0x80000204,
       "Data cannot be transferred or stored to the application because of the present device "
       "state"},
  };
  for (const Row& row : rows) {
    Rig r;
    r.net.d[row.joint].refuse_key = key(row.index, row.sub);
    r.net.d[row.joint].refuse_code = row.code;
    ASSERT_EQ(r.drives.init(*r.master, Rig::config()), Status::kOk);
    ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
    ASSERT_TRUE(r.run_until(DrivesState::kError, 400));
    EXPECT_EQ(r.drives.error(), DrivesError::kSdoAbort);
    EXPECT_EQ(r.drives.error_joint(), row.joint);
    EXPECT_EQ(r.drives.abort_code(), row.code);
    EXPECT_STREQ(c301::sdo_abort_name(r.drives.abort_code()), row.name);
    const ConfigFailure& f = r.drives.config_failure();
    EXPECT_EQ(f.index, row.index);
    EXPECT_EQ(f.sub, row.sub);
    EXPECT_FALSE(f.upload);
    EXPECT_EQ(f.value, row.value) << std::hex << row.index;
  }
  Rig r;
  r.net.d[2].device_type = 0x00000194;  // a CiA 404 device where a drive is expected
  ASSERT_EQ(r.drives.init(*r.master, Rig::config()), Status::kOk);
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kError, 400));
  EXPECT_EQ(r.drives.error(), DrivesError::kWrongDevice);
  EXPECT_EQ(r.drives.error_joint(), 2u);
  const ConfigFailure& f = r.drives.config_failure();
  EXPECT_EQ(f.index, 0x1000);
  EXPECT_EQ(f.sub, 0);
  EXPECT_TRUE(f.upload);
  EXPECT_EQ(f.value, 0x00000194u);
  EXPECT_EQ(f.expected, 402u);
  EXPECT_EQ(f.mask, 0xFFFFu);
  // A new configuration clears it.
  r.net.d[2].device_type = 0x00020192;
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  EXPECT_EQ(r.drives.config_failure().index, 0);
}

TEST(JointDrives, SilentDriveTimesOutTheSdo) {
  Rig r;
  ASSERT_EQ(r.drives.init(*r.master, Rig::config()), Status::kOk);
  ASSERT_EQ(r.bus.add_fault({can::FaultKind::kDrop, 0x600u + 3, false, 0}), Status::kOk);
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kError, 600));
  EXPECT_EQ(r.drives.error(), DrivesError::kSdoTimeout);
  EXPECT_EQ(r.drives.error_joint(), 2u);
  EXPECT_EQ(r.drives.abort_code(), 0x05040000u);
}

TEST(JointDrives, NonFiniteAndHugeTorques) {
  Rig r;
  r.bring_up();
  r.torque.fill(1.0);
  r.torque[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(r.cycle(), Status::kNonFinite);
  EXPECT_EQ(r.net.d[1].target, 0);
  EXPECT_EQ(r.net.d[0].target, 6);  // 1 N m of 176 N m = 5.68 per mille -> 6
  r.torque[1] = 1e12;
  EXPECT_EQ(r.cycle(), Status::kClamped);
  EXPECT_EQ(r.net.d[1].target, INT16_MAX);
}

// ------------------------------------------------------------------ both torque objects
namespace {
struct MappingCase {
  const char* name;
  TorqueObject object;
  std::array<std::uint32_t, 3> rpdo1, tpdo1, tpdo2;  // mapping words, 0 = unused
  std::size_t rpdo1_bytes;
};
// RPDO1 = controlword + target torque; statusword, position, torque actual and velocity
// in two TPDOs of at most 64 bits: 16 + 32 + 32 bits with the INTEGER32 torque do not
// fit TPDO1, so torque actual moves to TPDO2.
const MappingCase kMappings[] = {
    {"per_mille_0x6071",
     TorqueObject::kTargetTorquePerMille,
     {0x60400010, 0x60710010, 0},
     {0x60410010, 0x60640020, 0x60770010},
     {0x606C0020, 0, 0},
     4},
    {"fine_0x2071",
     TorqueObject::kTargetTorqueFine,
     {0x60400010, 0x20710020, 0},
     {0x60410010, 0x60640020, 0},
     {0x606C0020, 0x20770020, 0},
     6},
};

void expect_mapping(const EmulatedDrive& e, std::uint16_t map,
                    const std::array<std::uint32_t, 3>& words) {
  std::uint32_t n = 0;
  for (const std::uint32_t w : words) n += w != 0 ? 1u : 0u;
  EXPECT_EQ(e.od.at(key(map, 0)), n) << std::hex << map;
  for (std::uint8_t s = 1; s <= n; ++s)
    EXPECT_EQ(e.od.at(key(map, s)), words[s - 1u]) << std::hex << map << " " << +s;
}
}  // namespace

class JointDrivesMapping : public ::testing::TestWithParam<MappingCase> {};

TEST_P(JointDrivesMapping, ConfiguresThePdosOfTheTorqueObjectAndRunsTorque) {
  const MappingCase& c = GetParam();
  Rig r;
  ASSERT_EQ(r.drives.init(*r.master, Rig::config(c.object)), Status::kOk);
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  EXPECT_EQ(r.drives.config_steps_total(), kJointCount * 24u);  // 3 + 7 + 7/8 + 6/7 per drive
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 400));
  for (const EmulatedDrive& e : r.net.d) {
    expect_mapping(e, 0x1600, c.rpdo1);
    expect_mapping(e, 0x1A00, c.tpdo1);
    expect_mapping(e, 0x1A01, c.tpdo2);
    EXPECT_EQ(e.od.at(key(0x1400, 1)), 0x200u + e.node);
    EXPECT_EQ(e.od.at(key(0x1800, 1)), 0x40000180u + e.node);
    EXPECT_EQ(e.od.at(key(0x1801, 1)), 0x40000280u + e.node);
  }
  ASSERT_EQ(r.drives.activate(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kActive, 20));
  // Torques with a fractional part at the 0.1 mN m step: the per-mille object rounds them
  // to 0.176 N m, the fine one keeps them.
  for (std::size_t j = 0; j < kJointCount; ++j)
    r.torque[j] = 1.2345 * static_cast<double>(j + 1) - 4.0;
  for (int i = 0; i < 3; ++i) ASSERT_EQ(r.cycle(), Status::kOk);
  (void)r.bus.deliver(r.now + kMs / 2);
  ASSERT_EQ(r.drives.read(r.now + kMs / 2, r.fb), Status::kOk);
  EXPECT_EQ(r.fb.fresh, 0x7F);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const EmulatedDrive& e = r.net.d[j];
    EXPECT_EQ(e.rpdo_len, c.rpdo1_bytes);
    std::int64_t expected = 0;
    double applied = 0.0;
    if (c.object == TorqueObject::kTargetTorqueFine) {
      expected = std::lround(r.torque[j] * 1e4);
      applied = static_cast<double>(expected) * 1e-4;
      EXPECT_EQ(e.target_index, 0x2071);
    } else {
      expected = std::lround(r.torque[j] * 1e6 / kRated);
      applied = static_cast<double>(expected) * kRated * 1e-6;
      EXPECT_EQ(e.target_index, 0x6071);
    }
    EXPECT_EQ(e.target, expected) << j;
    EXPECT_NEAR(r.fb.tau[j], applied, 1e-12) << j;  // torque actual, TPDO1 resp. TPDO2
    EXPECT_DOUBLE_EQ(r.fb.q[j], e.position / kIncPerRad);
    EXPECT_DOUBLE_EQ(r.fb.qd[j], e.velocity / kVelPerRadS);
    EXPECT_EQ(r.fb.drive[j], c402::DriveState::kOperationEnabled);
  }
  // What each object resolves: the fine one within 0.05 mN m, per mille within 0.088 N m.
  const double step = c.object == TorqueObject::kTargetTorqueFine ? 1e-4 : kRated * 1e-6;
  for (std::size_t j = 0; j < kJointCount; ++j)
    EXPECT_LE(std::abs(r.fb.tau[j] - r.torque[j]), 0.5 * step + 1e-12);
  ASSERT_EQ(r.drives.deactivate(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 20));
  for (const EmulatedDrive& e : r.net.d) EXPECT_EQ(e.target, 0);
}

INSTANTIATE_TEST_SUITE_P(TorqueObjects, JointDrivesMapping, ::testing::ValuesIn(kMappings),
                         [](const ::testing::TestParamInfo<MappingCase>& i) {
                           return std::string(i.param.name);
                         });

namespace {
struct WriteCase {
  const char* name;
  double torque_nm;
  std::int64_t target;  // raw 0x2071, 0.1 mN m
  Status status;
};
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const WriteCase kFineWrites[] = {
    {"one_nm", 1.0, 10000, Status::kOk},
    {"to_nearest", -12.34567, -123457, Status::kOk},  // to nearest
    {"below_half_a_step", 0.00004, 0, Status::kOk},   // below half a step
    {"above_half_a_step_negative", -0.00006, -1, Status::kOk},
    {"rated_torque", 176.0, 1760000, Status::kOk},  // the drive limits to 0x6072, not the facade
    {"nan", kNaN, 0, Status::kNonFinite},
    {"infinity", std::numeric_limits<double>::infinity(), 0, Status::kNonFinite},
    {"saturated_high", 1e12, INT32_MAX, Status::kClamped},
    {"saturated_low", -1e12, INT32_MIN, Status::kClamped},
};
}  // namespace

class JointDrivesFineWrite : public ::testing::TestWithParam<WriteCase> {};

TEST_P(JointDrivesFineWrite, RoundsAndSaturatesToInteger32) {
  const WriteCase& c = GetParam();
  Rig r;
  r.bring_up(TorqueObject::kTargetTorqueFine);
  r.torque.fill(0.5);
  r.torque[3] = c.torque_nm;
  EXPECT_EQ(r.cycle(), c.status);
  EXPECT_EQ(r.net.d[3].target, c.target);
  EXPECT_EQ(r.net.d[3].target_index, 0x2071);
  EXPECT_EQ(r.net.d[0].target, 5000);  // the others are sent
  EXPECT_EQ(r.net.d[6].target, 5000);
}

INSTANTIATE_TEST_SUITE_P(TorqueObjects, JointDrivesFineWrite, ::testing::ValuesIn(kFineWrites),
                         [](const ::testing::TestParamInfo<WriteCase>& i) {
                           return std::string(i.param.name);
                         });

TEST(JointDrives, InitRejectsAnUnknownTorqueObject) {
  can::InprocBus bus;
  JointDrives jd;
  JointDrivesConfig c = Rig::config();
  c.torque_object = static_cast<TorqueObject>(7);
  EXPECT_EQ(jd.init(*bus.attach(), c), Status::kInvalidArgument);
  EXPECT_EQ(jd.state(), DrivesState::kUnconfigured);
}

TEST(JointDrives, FineDriveFaultWhileActiveIsAnErrorWithZeroTorque) {
  Rig r;
  r.bring_up(TorqueObject::kTargetTorqueFine);
  r.torque.fill(5.0);
  (void)r.cycle();
  for (const EmulatedDrive& e : r.net.d) EXPECT_EQ(e.target, 50000);
  r.net.d[4].dsm.on_event(c402::DriveEvent::kFault);
  for (int i = 0; i < 3; ++i) (void)r.cycle();
  EXPECT_EQ(r.drives.state(), DrivesState::kError);
  EXPECT_EQ(r.drives.error(), DrivesError::kDriveFault);
  EXPECT_EQ(r.drives.error_joint(), 4u);
  for (const EmulatedDrive& e : r.net.d) EXPECT_EQ(e.target, 0);
}

// ------------------------------------------------------------------ per-node settings
// JointDrivesConfig::per_node: a node's heartbeat and SDO timeouts and a drive's torque
// object, each over the facade-wide value when set (a bus file's per-node keys).
namespace {
struct ResolveCase {
  const char* name;
  std::size_t slot;
  NodeSettings node;
  std::uint64_t heartbeat_ns, sdo_ns;
  TorqueObject object;
};
constexpr std::uint64_t kHb = 100 * kMs, kSdo = 50 * kMs;
const ResolveCase kResolve[] = {
    {"unset_joint", 2, {}, kHb, kSdo, TorqueObject::kTargetTorqueFine},
    {"heartbeat_only",
     0,
     {250 * kMs, 0, false, {}},
     250 * kMs,
     kSdo,
     TorqueObject::kTargetTorqueFine},
    {"sdo_only", 6, {0, 5 * kMs, false, {}}, kHb, 5 * kMs, TorqueObject::kTargetTorqueFine},
    {"torque_object_only",
     3,
     {0, 0, true, TorqueObject::kTargetTorquePerMille},
     kHb,
     kSdo,
     TorqueObject::kTargetTorquePerMille},
    {"all_three",
     5,
     {40 * kMs, 20 * kMs, true, TorqueObject::kTargetTorquePerMille},
     40 * kMs,
     20 * kMs,
     TorqueObject::kTargetTorquePerMille},
    {"sensor_timeouts",
     kSensorSlot,
     {300 * kMs, 80 * kMs, false, {}},
     300 * kMs,
     80 * kMs,
     TorqueObject::kTargetTorqueFine},  // the sensor: torque_object_of is the facade's
    {"past_the_slots", kSensorSlot + 1, {}, kHb, kSdo, TorqueObject::kTargetTorqueFine},
};
}  // namespace

TEST(JointDrivesPerNode, NodeValuesOverTheFacadeWideOnes) {
  for (const ResolveCase& c : kResolve) {
    JointDrivesConfig cfg = Rig::config(TorqueObject::kTargetTorqueFine);
    cfg.heartbeat_timeout_ns = kHb;
    cfg.sdo_timeout_ns = kSdo;
    if (c.slot < cfg.per_node.size()) cfg.per_node[c.slot] = c.node;
    EXPECT_EQ(heartbeat_timeout_of(cfg, c.slot), c.heartbeat_ns) << c.name;
    EXPECT_EQ(sdo_timeout_of(cfg, c.slot), c.sdo_ns) << c.name;
    EXPECT_EQ(torque_object_of(cfg, c.slot), c.object) << c.name;
    // The other slots keep the facade-wide values.
    for (std::size_t s = 0; s < cfg.per_node.size(); ++s) {
      if (s == c.slot) continue;
      EXPECT_EQ(heartbeat_timeout_of(cfg, s), kHb) << c.name << " slot " << s;
      EXPECT_EQ(sdo_timeout_of(cfg, s), kSdo) << c.name << " slot " << s;
    }
  }
}

namespace {
struct RangeCase {
  const char* name;
  std::size_t slot;
  NodeSettings node;
  Status init;
};
const RangeCase kRanges[] = {
    {"defaults", 0, {}, Status::kOk},
    {"heartbeat_one_cycle", 1, {1 * kMs, 0, false, {}}, Status::kOk},
    {"heartbeat_below_a_cycle", 1, {kMs - 1, 0, false, {}}, Status::kInvalidArgument},
    {"sdo_short", 4, {0, 1, false, {}}, Status::kOk},
    {"per_mille_drive", 6, {0, 0, true, TorqueObject::kTargetTorquePerMille}, Status::kOk},
    {"unknown_torque_object",
     2,
     {0, 0, true, static_cast<TorqueObject>(7)},
     Status::kInvalidArgument},
    {"torque_object_of_the_sensor",
     kSensorSlot,
     {0, 0, true, TorqueObject::kTargetTorqueFine},
     Status::kInvalidArgument},
    {"sensor_heartbeat", kSensorSlot, {500 * kMs, 0, false, {}}, Status::kOk},
};
}  // namespace

TEST(JointDrivesPerNode, InitChecksTheNodeValues) {
  for (const RangeCase& c : kRanges) {
    can::InprocBus bus;
    JointDrives jd;
    JointDrivesConfig cfg = Rig::config();
    cfg.per_node[c.slot] = c.node;
    EXPECT_EQ(jd.init(*bus.attach(), cfg), c.init) << c.name;
  }
}

// Joint 3 per mille on a facade that maps the fine object: its PDOs are the per-mille
// ones, the others' the fine ones, and each drive receives its torque in its own object.
TEST(JointDrivesPerNode, EachDriveMapsItsOwnTorqueObject) {
  Rig r;
  JointDrivesConfig cfg = Rig::config(TorqueObject::kTargetTorqueFine);
  cfg.per_node[2].torque_object_set = true;
  cfg.per_node[2].torque_object = TorqueObject::kTargetTorquePerMille;
  ASSERT_EQ(r.drives.init(*r.master, cfg), Status::kOk);
  ASSERT_EQ(r.drives.configure(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 400));
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const MappingCase& m = kMappings[j == 2 ? 0 : 1];
    expect_mapping(r.net.d[j], 0x1600, m.rpdo1);
    expect_mapping(r.net.d[j], 0x1A00, m.tpdo1);
    expect_mapping(r.net.d[j], 0x1A01, m.tpdo2);
  }
  ASSERT_EQ(r.drives.activate(r.now), Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kActive, 20));
  for (std::size_t j = 0; j < kJointCount; ++j)
    r.torque[j] = 1.2345 * static_cast<double>(j + 1) - 4.0;
  for (int i = 0; i < 3; ++i) ASSERT_EQ(r.cycle(), Status::kOk);
  (void)r.bus.deliver(r.now + kMs / 2);
  ASSERT_EQ(r.drives.read(r.now + kMs / 2, r.fb), Status::kOk);
  EXPECT_EQ(r.fb.fresh, 0x7F);
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const EmulatedDrive& e = r.net.d[j];
    const bool per_mille = j == 2;
    EXPECT_EQ(e.target_index, per_mille ? 0x6071 : 0x2071) << j;
    EXPECT_EQ(e.rpdo_len, per_mille ? 4u : 6u) << j;
    const std::int64_t expected =
        per_mille ? std::lround(r.torque[j] * 1e6 / kRated) : std::lround(r.torque[j] * 1e4);
    EXPECT_EQ(e.target, expected) << j;
    const double applied = per_mille ? static_cast<double>(expected) * kRated * 1e-6
                                     : static_cast<double>(expected) * 1e-4;
    EXPECT_NEAR(r.fb.tau[j], applied, 1e-12) << j;
    EXPECT_DOUBLE_EQ(r.fb.q[j], e.position / kIncPerRad) << j;
  }
}

// A drive's own heartbeat timeout: 1 s for joint 6 outlasts the facade-wide 100 ms
// (HeartbeatLossIsAnError loses joint 3 within 200 cycles), 30 ms for joint 2 is lost
// sooner than 100 ms would be.
TEST(JointDrivesPerNode, EachNodeHasItsOwnHeartbeatTimeout) {
  auto cycles_to_loss = [](std::size_t joint, std::uint64_t own_ns, int max_cycles) {
    Rig r;
    JointDrivesConfig cfg = Rig::config();
    cfg.per_node[joint].heartbeat_timeout_ns = own_ns;
    EXPECT_EQ(r.drives.init(*r.master, cfg), Status::kOk);
    EXPECT_EQ(r.drives.configure(r.now), Status::kOk);
    EXPECT_TRUE(r.run_until(DrivesState::kInactive, 400));
    EXPECT_EQ(r.drives.activate(r.now), Status::kOk);
    EXPECT_TRUE(r.run_until(DrivesState::kActive, 20));
    r.net.d[joint].silent = true;
    int n = 0;
    while (n < max_cycles && r.drives.state() != DrivesState::kError) {
      (void)r.cycle();
      ++n;
    }
    if (r.drives.state() == DrivesState::kError) {
      EXPECT_EQ(r.drives.error(), DrivesError::kHeartbeatLost);
      EXPECT_EQ(r.drives.error_joint(), joint);
    }
    return n;
  };
  const int wide = cycles_to_loss(5, 0, 2000);
  const int long_own = cycles_to_loss(5, 1000 * kMs, 2000);
  const int short_own = cycles_to_loss(1, 30 * kMs, 2000);
  EXPECT_GE(wide, 80);
  EXPECT_LE(wide, 130);
  EXPECT_GE(long_own, 980);
  EXPECT_LE(long_own, 1030);
  EXPECT_GE(short_own, 10);
  EXPECT_LE(short_own, 60);
}

// A node's own SDO timeout: joint 3 never answers; with 10 ms of its own the transfer
// times out 40 cycles sooner than with the facade-wide 50 ms.
TEST(JointDrivesPerNode, EachNodeHasItsOwnSdoTimeout) {
  auto cycles_to_timeout = [](std::uint64_t own_ns) {
    Rig r;
    JointDrivesConfig cfg = Rig::config();
    cfg.per_node[2].sdo_timeout_ns = own_ns;
    EXPECT_EQ(r.drives.init(*r.master, cfg), Status::kOk);
    EXPECT_EQ(r.bus.add_fault({can::FaultKind::kDrop, 0x600u + 3, false, 0}), Status::kOk);
    EXPECT_EQ(r.drives.configure(r.now), Status::kOk);
    int n = 0;
    while (n < 2000 && r.drives.state() != DrivesState::kError) {
      (void)r.cycle();
      ++n;
    }
    EXPECT_EQ(r.drives.error(), DrivesError::kSdoTimeout);
    EXPECT_EQ(r.drives.error_joint(), 2u);
    return n;
  };
  const int wide = cycles_to_timeout(0);
  const int own = cycles_to_timeout(10 * kMs);
  EXPECT_NEAR(wide - own, 40, 2) << wide << " vs " << own;
}

// The facade's COB-ID dispatch on two buses (issue 23 made the route table per bus): a
// drive's TPDO counts as wrong_bus on the other bus and is not decoded there, the same
// frame on the drive's own bus is decoded, a COB-ID of no node of ours counts as
// unknown_id on either bus, and an extended id never matches a node.
TEST(JointDrives, FramesOfANodeOnTheOtherBusAreCountedNotDecoded) {
  can::InprocBus bus0, bus1;
  can::InprocPort* m0 = bus0.attach();
  can::InprocPort* m1 = bus1.attach();
  can::InprocPort* n0 = bus0.attach();
  can::InprocPort* n1 = bus1.attach();
  ASSERT_TRUE(m0 && m1 && n0 && n1);
  JointDrivesConfig cfg{};  // joints 1-4 on bus 0, 5-7 on bus 1
  cfg.sensor.node = 0;
  cfg.pdo_format = c301::PdoFormat::kClassic;
  cfg.rated_torque_mnm.fill(kRated);
  cfg.increments_per_rad.fill(kIncPerRad);
  cfg.velocity_units_per_rad_s.fill(kVelPerRadS);
  ASSERT_EQ(cfg.bus[4], 1u);
  can::Port* const ports[] = {m0, m1};
  JointDrives drives;
  ASSERT_EQ(drives.init(std::span<can::Port* const>(ports), cfg), Status::kOk);
  // TPDO2 of joint 5 (node 5): velocity actual 2000 units, torque actual unmapped.
  Frame f{};
  const std::uint8_t data[] = {0xD0, 0x07, 0x00, 0x00};
  ASSERT_EQ(can::make_classic(c301::cob::kTpdo1Base + c301::cob::kPdoStep + cfg.node[4], data, f),
            Status::kOk);
  JointFeedback fb{};
  ASSERT_EQ(n0->send(f), Status::kOk);  // on bus 0: not where node 5 is
  (void)bus0.deliver(kMs);
  ASSERT_EQ(drives.read(kMs, fb), Status::kOk);
  EXPECT_EQ(drives.counters().wrong_bus, 1u);
  EXPECT_EQ(drives.counters().unknown_id, 0u);
  EXPECT_EQ(fb.qd[4], 0.0);
  ASSERT_EQ(n1->send(f), Status::kOk);  // on bus 1: decoded
  (void)bus1.deliver(2 * kMs);
  ASSERT_EQ(drives.read(2 * kMs, fb), Status::kOk);
  EXPECT_EQ(drives.counters().wrong_bus, 1u);
  EXPECT_EQ(fb.qd[4], 2000.0 / kVelPerRadS);
  Frame other{};
  ASSERT_EQ(can::make_classic(c301::cob::kTpdo1Base + 0x30, data, other), Status::kOk);
  Frame ext{};
  ASSERT_EQ(can::make_classic(f.id, data, ext, /*extended=*/true), Status::kOk);
  ASSERT_EQ(n0->send(other), Status::kOk);
  ASSERT_EQ(n1->send(other), Status::kOk);
  ASSERT_EQ(n1->send(ext), Status::kOk);
  (void)bus0.deliver(3 * kMs);
  (void)bus1.deliver(3 * kMs);
  ASSERT_EQ(drives.read(3 * kMs, fb), Status::kOk);
  EXPECT_EQ(drives.counters().unknown_id, 3u);
  EXPECT_EQ(drives.counters().wrong_bus, 1u);
  EXPECT_EQ(drives.counters().malformed, 0u);
}
