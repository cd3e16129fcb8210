// The host programs' CANopen behaviour that a check against CANopenNode found wrong or
// under-reported (issue 20, item 5), on the in-process bus with the emulated nodes: the
// end-of-run sequence of lwrctl-ctrl against its documentation, and the facade's error
// messages (the object and the abort's name; the value a wrong device returned).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "bus/arm_bus.hpp"
#include "emu_rig.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"

using namespace emu_test;
namespace sim = lwrctl::sim;

namespace {

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string documented_sequence() {
  std::string s;
  for (const std::uint16_t cw : sim::kEndOfRunControlwords) {
    char b[16];
    std::snprintf(b, sizeof b, "%s0x%04X", s.empty() ? "" : ", ", static_cast<unsigned>(cw));
    s += b;
  }
  return s;  // "0x0007, 0x0006, 0x0000"
}

}  // namespace

// lwrctl-ctrl's end of a run (sim::end_run_on_bus) on the arm's two FD buses: per drive,
// the controlwords of its RPDO1 from the deactivation on, repeats removed, are the
// documented sequence; every RPDO carries zero torque; the last frame the master sends
// on each bus is NMT stop to all nodes (0x000: 02 00), and the nodes are stopped. The
// documentation (docs/vcan.md and lwrctl-ctrl --help) states this sequence.
TEST(EndOfRun, ControlwordsAndNmtStopAreTheDocumentedOnes) {
  TwoBusRig r;
  r.bring_up();
  r.torque.fill(3.0);
  for (int i = 0; i < 5; ++i) (void)r.cycle();
  ASSERT_EQ(r.jd.state(), hal::DrivesState::kActive);  // the run's last RPDOs said 0x000F
  std::array<std::size_t, 2> from{};
  for (std::size_t b = 0; b < 2; ++b) from[b] = r.buses[b].log.frames.size();
  can::Port* const ports[] = {r.buses[0].master, r.buses[1].master};
  // One cycle of the program: the frames sent reach the nodes, they answer, time passes.
  auto next_cycle = [&] {
    r.deliver(r.now + kMs / 4);
    for (auto& b : r.buses) b.rack.step(r.now + kMs / 4);
    r.now += kMs;
    r.deliver(r.now);
    return r.now;
  };
  const bool disabled =
      sim::end_run_on_bus(r.jd, std::span<can::Port* const>(ports), r.now, next_cycle);
  (void)next_cycle();  // the NMT stop reaches the nodes
  EXPECT_TRUE(disabled);
  for (std::size_t j = 0; j < hal::kJointCount; ++j) {
    const std::size_t b = r.layout.bus[j];
    const std::uint32_t rpdo1 = 0x200u + r.layout.node[j];
    std::vector<std::uint16_t> seq;
    for (std::size_t i = from[b]; i < r.buses[b].log.frames.size(); ++i) {
      const can::Frame& f = r.buses[b].log.frames[i];
      if (f.id != rpdo1) continue;
      const auto cw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
      EXPECT_EQ(le32(f, 2), 0u) << "joint " << j + 1 << ": zero torque (0x2071) while disabling";
      if (seq.empty() || seq.back() != cw) seq.push_back(cw);
    }
    EXPECT_EQ(seq, std::vector<std::uint16_t>(sim::kEndOfRunControlwords.begin(),
                                              sim::kEndOfRunControlwords.end()))
        << "joint " << j + 1;
    EXPECT_EQ(r.drives[j]->state(), c402::DriveState::kSwitchOnDisabled);
    EXPECT_EQ(r.drives[j]->nmt(), c301::NmtState::kStopped);
  }
  EXPECT_EQ(r.sensor->nmt(), c301::NmtState::kStopped);
  for (std::size_t b = 0; b < 2; ++b) {
    // The master's frames: RPDOs (0x200 + node), SYNC (0x080), NMT (0x000).
    const can::Frame* last = nullptr;
    for (std::size_t i = from[b]; i < r.buses[b].log.frames.size(); ++i) {
      const can::Frame& f = r.buses[b].log.frames[i];
      if (f.id == 0x000 || f.id == 0x080 || (f.id & 0x780u) == 0x200u) last = &f;
    }
    ASSERT_NE(last, nullptr);
    EXPECT_EQ(last->id, 0x000u) << "bus " << b;
    EXPECT_EQ(last->len, 2);
    EXPECT_EQ(last->data[0], 0x02);  // stop
    EXPECT_EQ(last->data[1], 0x00);  // all nodes
  }
  // The documentation says what the bus carries.
  const std::string phrase = "controlword " + documented_sequence() + ", then NMT stop";
  const std::string vcan = read_file(std::string(LWRCTL_SOURCE_DIR) + "/docs/vcan.md");
  EXPECT_NE(vcan.find(phrase), std::string::npos) << "docs/vcan.md does not say: " << phrase;
  EXPECT_EQ(vcan.find("quick stop, then disable"), std::string::npos);
#ifdef LWRCTL_CTRL_EXE
  std::string help;
  if (FILE* p = popen(LWRCTL_CTRL_EXE " --help", "r")) {
    char buf[512];
    for (std::size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) help.append(buf, n);
    (void)pclose(p);
  }
  std::string flat;  // the help wraps lines
  for (const char c : help) flat += c == '\n' ? ' ' : c;
  for (const std::uint16_t cw : sim::kEndOfRunControlwords) {
    char b[8];
    std::snprintf(b, sizeof b, "0x%04X", static_cast<unsigned>(cw));
    EXPECT_NE(flat.find(b), std::string::npos) << "lwrctl-ctrl --help does not name " << b;
  }
  EXPECT_EQ(flat.find("quick stop, disable"), std::string::npos) << help;
  EXPECT_NE(flat.find("NMT stop"), std::string::npos) << help;
#endif
}

// ------------------------------------------------------------------ error messages
// A refused configuration write names the object, the value, the abort code and its
// CiA 301 Table 22 name: drive 3's RPDO2 maps 0x2071 already (by another tool), so the
// facade's per-mille RPDO1 (0x6071) is refused when its mapping is enabled (0x06040043).
TEST(FacadeErrorMessage, SdoAbortNamesObjectAndAbort) {
  Rig r;
  can::Frame f{};
  for (const auto& [index, sub, value, size] :
       std::initializer_list<std::tuple<std::uint16_t, std::uint8_t, std::uint32_t, std::uint8_t>>{
           {0x1601, 0, 0, 1}, {0x1601, 1, 0x20710020, 4}, {0x1601, 0, 1, 1}}) {
    ASSERT_EQ(c301::encode_download_request(3, index, sub, value, size, f), hal::Status::kOk);
    r.tool.send(f);
    (void)r.bus.deliver(r.now);
    r.rack.step(r.now);
  }
  ASSERT_EQ(r.drives[2]->value(0x1601, 1), 0x20710020);
  ASSERT_EQ(r.jd.init(*r.master, r.config()), hal::Status::kOk);
  ASSERT_EQ(r.jd.configure(r.now), hal::Status::kOk);
  ASSERT_TRUE(r.run_until(hal::DrivesState::kError, 600));
  const std::string m = sim::describe_facade_error(r.jd);
  EXPECT_NE(m.find("SDO abort, joint 3 (node 3)"), std::string::npos) << m;
  EXPECT_NE(m.find("0x1600:00 = 0x00000002"), std::string::npos) << m;
  EXPECT_NE(m.find("0x06040043 (General parameter incompatibility reason)"), std::string::npos)
      << m;
}

// A node of the wrong kind: the message says what it answered and what was expected.
TEST(FacadeErrorMessage, WrongDeviceSaysReadAndExpected) {
  Rig r;
  hal::JointDrivesConfig c = r.config();
  c.node[6] = 8;  // the sensor (0x1000 = 0x00000194, CiA 404) where a drive is expected
  c.sensor.node = 0;
  ASSERT_EQ(r.jd.init(*r.master, c), hal::Status::kOk);
  ASSERT_EQ(r.jd.configure(r.now), hal::Status::kOk);
  ASSERT_TRUE(r.run_until(hal::DrivesState::kError, 600));
  const std::string m = sim::describe_facade_error(r.jd);
  EXPECT_NE(m.find("wrong device type, joint 7"), std::string::npos) << m;
  EXPECT_NE(m.find("0x1000:00 read 0x00000194"), std::string::npos) << m;
  EXPECT_NE(m.find("expected 0x0192 in the bits 0x0000FFFF"), std::string::npos) << m;
}

// Table-driven: every kind of error, its message parts.
namespace {
struct MessageCase {
  sim::FacadeError e;
  std::vector<std::string> parts;
};
}  // namespace

TEST(FacadeErrorMessage, EveryErrorKind) {
  using E = hal::DrivesError;
  const hal::ConfigFailure map_entry{0x1A00, 2, false, 0x60640020, 0, 0};
  const hal::ConfigFailure device{0x1000, 0, true, 0x00020191, 402, 0xFFFF};
  const MessageCase cases[] = {
      {{E::kSdoAbort, 5, 6, 0, 0x06040041, map_entry},
       {"SDO abort, joint 6 (node 6): write of 0x1A00:02 = 0x60640020 refused with 0x06040041 "
        "(Object cannot be mapped to the PDO)"}},
      {{E::kSdoAbort, 2, 3, 0, 0x08000022, {0x1400, 1, false, 0x80000203, 0, 0}},
       {"0x1400:01",
        "0x08000022 (Data cannot be transferred or stored to the application because of the "
        "present device state)"}},
      {{E::kSdoAbort, hal::kSensorSlot, 8, 0, 0x06090031, {0x1017, 0, false, 20, 0, 0}},
       {"force sensor (node 8)", "0x1017:00 = 0x00000014", "Value of parameter written too high"}},
      {{E::kSdoTimeout, 2, 3, 0, 0x05040000, {0x1000, 0, true, 0, 402, 0xFFFF}},
       {"SDO timeout, joint 3 (node 3): read of 0x1000:00 not answered in time",
        "0x05040000 (SDO protocol timed out)"}},
      {{E::kSdoProtocol, 0, 1, 0, 0x05040001, {0x6060, 0, false, 10, 0, 0}},
       {"SDO protocol error", "0x6060:00 = 0x0000000A",
        "Client/server command specifier not valid or unknown"}},
      {{E::kWrongDevice, 1, 2, 0, 0, device},
       {"wrong device type, joint 2 (node 2): 0x1000:00 read 0x00020191, expected 0x0192 in the "
        "bits 0x0000FFFF"}},
      {{E::kDriveFault, 3, 4, 0x4310, 0, {}}, {"drive fault, joint 4 (node 4, last EMCY 0x4310)"}},
      {{E::kHeartbeatLost, hal::kSensorSlot, 8, 0, 0, {}},
       {"heartbeat lost, force sensor (node 8"}},
  };
  for (const MessageCase& c : cases) {
    const std::string m = sim::describe_facade_error(c.e);
    for (const std::string& p : c.parts)
      EXPECT_NE(m.find(p), std::string::npos) << m << "\n  lacks: " << p;
  }
}
