// Strict emulated CiA 402 drives and force sensor (sim_host/emulated) against the hal:
// the JointDrives facade through configure -> activate -> 100 cycles -> deactivate
// (both torque objects), the one-cycle delay, the scaling round trip, every SDO abort
// code, one target torque object per drive, refused controlwords, mapping refused in
// operational, zero torque outside operation enabled, heartbeat loss, EMCY on injected
// faults; docs/hal.md against the dictionaries.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "emu_rig.hpp"
#include "lwrctl/hal/cia402/objects.hpp"

using namespace emu_test;
using c402::DriveState;
using hal::DrivesState;

namespace {

double quantized(double tau_nm, hal::TorqueObject t = hal::TorqueObject::kTargetTorquePerMille) {
  if (t == hal::TorqueObject::kTargetTorqueFine) {
    std::int32_t fine = 0;
    (void)c402::torque_to_fine(tau_nm, fine);
    return c402::fine_to_torque(fine);
  }
  std::int16_t pm = 0;
  (void)c402::torque_to_per_mille(tau_nm, kRated, pm);
  return c402::per_mille_to_torque(pm, kRated);
}

// An RPDO1 of the standard sequence (CiA 301 §7.2.2.4) by SDO: disable, entries, enable.
void map_rpdo1(Bench& b, std::initializer_list<std::uint32_t> entries) {
  ASSERT_EQ(b.write(3, 0x1400, 1, 0x80000203, 4).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1600, 0, 0, 1).abort, 0u);
  std::uint8_t sub = 1;
  for (const std::uint32_t e : entries) ASSERT_EQ(b.write(3, 0x1600, sub++, e, 4).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1600, 0, static_cast<std::uint32_t>(entries.size()), 1).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1400, 1, 0x00000203, 4).abort, 0u);
}

double commanded(int k, std::size_t j) { return 20.0 * std::sin(0.05 * k + static_cast<double>(j)); }

}  // namespace

// ------------------------------------------------------------------ NMT
TEST(EmulatedNmt, BootUpThenPreOperationalAndTheCommands) {
  Bench b;
  ASSERT_TRUE(b.tool.last(0x703).has_value());
  EXPECT_EQ(b.tool.last(0x703)->len, 1);
  EXPECT_EQ(b.tool.last(0x703)->data[0], 0x00);  // boot-up
  EXPECT_EQ(b.drive.nmt(), c301::NmtState::kPreOperational);
  struct Row {
    c301::NmtCommand cmd;
    std::uint8_t addressed;
    c301::NmtState expected;
    bool boot_up;
  };
  const Row rows[] = {
      {c301::NmtCommand::kStart, 3, c301::NmtState::kOperational, false},
      {c301::NmtCommand::kStop, 4, c301::NmtState::kOperational, false},  // another node
      {c301::NmtCommand::kStop, 0, c301::NmtState::kStopped, false},      // broadcast
      {c301::NmtCommand::kEnterPreOperational, 3, c301::NmtState::kPreOperational, false},
      {c301::NmtCommand::kStart, 0, c301::NmtState::kOperational, false},
      {c301::NmtCommand::kResetCommunication, 3, c301::NmtState::kPreOperational, true},
      {c301::NmtCommand::kStart, 3, c301::NmtState::kOperational, false},
      {c301::NmtCommand::kResetNode, 3, c301::NmtState::kPreOperational, true},
  };
  for (const Row& r : rows) {
    const std::size_t boots = b.tool.count(0x703);
    b.tool.nmt(r.cmd, r.addressed);
    b.run();
    EXPECT_EQ(b.drive.nmt(), r.expected) << static_cast<int>(r.cmd);
    EXPECT_EQ(b.tool.count(0x703) - boots, r.boot_up ? 1u : 0u) << static_cast<int>(r.cmd);
  }
}

TEST(EmulatedNmt, ResetsRestoreTheirAreaOnly) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x1017, 0, 10, 2).abort, 0u);
  ASSERT_EQ(b.write(3, 0x6072, 0, 500, 2).abort, 0u);
  b.tool.nmt(c301::NmtCommand::kResetCommunication, 3);
  b.run();
  EXPECT_EQ(b.drive.value(0x1017, 0), 0);
  EXPECT_EQ(b.drive.value(0x6072, 0), 500);  // application area survives reset communication
  b.tool.nmt(c301::NmtCommand::kResetNode, 3);
  b.run();
  EXPECT_EQ(b.drive.value(0x6072, 0), 1000);
}

TEST(EmulatedNmt, StoppedNodeAnswersOnlyNmtAndKeepsItsHeartbeat) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x1017, 0, 1, 2).abort, 0u);
  b.tool.nmt(c301::NmtCommand::kStop, 3);
  b.run();
  EXPECT_FALSE(b.read(3, 0x6041, 0).answered);  // no SDO in stopped
  for (int i = 0; i < 8; ++i) b.run();
  ASSERT_TRUE(b.tool.last(0x703).has_value());
  EXPECT_EQ(b.tool.last(0x703)->data[0], 0x04);  // heartbeat says stopped
  b.tool.nmt(c301::NmtCommand::kEnterPreOperational, 3);
  b.run();
  EXPECT_TRUE(b.read(3, 0x6041, 0).answered);
}

// ------------------------------------------------------------------ SDO server
namespace {
struct SdoCase {
  const char* name;
  std::uint8_t node;
  bool operational;
  bool upload;
  std::uint16_t index;
  std::uint8_t sub;
  std::uint32_t value;
  std::uint8_t size;
  std::uint32_t abort;  // 0 = success
};

const SdoCase kSdoCases[] = {
    {"read existing", 3, false, true, 0x6076, 0, 0, 0, 0},
    {"object does not exist", 3, false, true, 0x5FFF, 0, 0, 0, 0x06020000},
    {"object does not exist on write", 3, false, false, 0x6099, 0, 1, 1, 0x06020000},
    {"sub-index does not exist", 3, false, true, 0x6041, 5, 0, 0, 0x06090011},
    {"sub-index does not exist (TPDO event timer)", 3, false, false, 0x1800, 5, 10, 2, 0x06090011},
    {"read-only", 3, false, false, 0x6041, 0, 1, 2, 0x06010002},
    {"const", 3, false, false, 0x1000, 0, 1, 4, 0x06010002},
    {"write-only", 3, false, true, 0x2002, 0, 0, 0, 0x06010001},
    {"invalid value: unsupported mode", 3, false, false, 0x6060, 0, 1, 1, 0x06090030},
    {"invalid value: fault code class none", 3, false, false, 0x2002, 0, 0x0001, 2, 0x06090030},
    {"value too high", 3, false, false, 0x6072, 0, 4000, 2, 0x06090031},
    {"value too high: target above max torque", 3, false, false, 0x6071, 0, 1001, 2, 0x06090031},
    {"value too low: target below -max torque", 3, false, false, 0x6071, 0, 0xFC17 /* -1001 */, 2,
     0x06090032},
    {"value too low: quick stop option -1", 3, false, false, 0x605A, 0, 0xFFFF, 2, 0x06090032},
    // 0x2071 in 0.1 mN m against 0x6072 = 1000 per mille of 176 N m = 1 760 000.
    {"value too high: 0x2071 above max torque", 3, false, false, 0x2071, 0, 1760001, 4, 0x06090031},
    {"value too low: 0x2071 below -max torque", 3, false, false, 0x2071, 0,
     static_cast<std::uint32_t>(-1760001), 4, 0x06090032},
    {"0x2071 at max torque", 3, false, false, 0x2071, 0, static_cast<std::uint32_t>(-1760000), 4,
     0},
    {"length mismatch: 0x2071 is INTEGER32", 3, false, false, 0x2071, 0, 5, 2, 0x06070010},
    {"read-only: 0x2077", 3, false, false, 0x2077, 0, 1, 4, 0x06010002},
    {"read 0x2077", 3, false, true, 0x2077, 0, 0, 0, 0},
    {"object does not exist: no torque source selector", 3, false, true, 0x2001, 0, 0, 0,
     0x06020000},
    {"length mismatch", 3, false, false, 0x6040, 0, 6, 4, 0x06070010},
    {"length mismatch (1 for 2)", 3, false, false, 0x1017, 0, 6, 1, 0x06070010},
    {"general error: save without memory", 3, false, false, 0x1010, 1, 0x65766173, 4, 0x08000000},
    {"cannot transfer: wrong save signature", 3, false, false, 0x1010, 1, 0x12345678, 4,
     0x08000020},
    {"device state: mapping of a valid PDO", 3, false, false, 0x1A00, 0, 0, 1, 0x08000022},
    {"device state: entry of a valid PDO", 3, false, false, 0x1A00, 1, 0x60640020, 4, 0x08000022},
    // CiA 301 §7.5.2.35 / .37: only the COB-ID (bits 0-29) and the inhibit time are
    // frozen while a PDO is valid; its transmission type may be written.
    {"transmission type of a valid TPDO", 3, false, false, 0x1800, 2, 2, 1, 0},
    {"transmission type 0 of a valid TPDO", 3, false, false, 0x1800, 2, 0, 1, 0},
    {"transmission type of a valid RPDO", 3, false, false, 0x1400, 2, 0, 1, 0},
    {"invalid value: reserved transmission type of a valid PDO", 3, false, false, 0x1800, 2, 241, 1,
     0x06090030},
    {"invalid value: TPDO type 254 (no event source)", 3, false, false, 0x1800, 2, 254, 1,
     0x06090030},
    {"device state: transmission type in operational", 3, true, false, 0x1800, 2, 2, 1, 0x08000022},
    {"const: highest sub of a PDO communication parameter", 3, false, false, 0x1800, 0, 2, 1,
     0x06010002},
    {"invalid value: COB-ID change of a valid PDO", 3, false, false, 0x1800, 1, 0x40000190, 4,
     0x06090030},
    {"invalid value: 29-bit COB-ID", 3, false, false, 0x1801, 1, 0xA0000283, 4, 0x06090030},
    {"device state: disable a PDO in operational", 3, true, false, 0x1800, 1, 0xC0000183, 4,
     0x08000022},
    {"device state: mapping in operational", 3, true, false, 0x1A01, 0, 0, 1, 0x08000022},
    {"write accepted in operational", 3, true, false, 0x1017, 0, 20, 2, 0},
    {"sensor: no CiA 402 objects", 8, false, true, 0x6041, 0, 0, 0, 0x06020000},
    {"sensor: range too low", 8, false, false, 0x2102, 0, 0, 4, 0x06090032},
    {"sensor: force read-only", 8, false, false, 0x2100, 1, 5, 4, 0x06010002},
    {"sensor: force readable", 8, false, true, 0x2100, 3, 0, 0, 0},
};
}  // namespace

class EmulatedSdoAbort : public ::testing::TestWithParam<SdoCase> {};

TEST_P(EmulatedSdoAbort, AnswersWithTheStandardCode) {
  const SdoCase& c = GetParam();
  Bench b;
  if (c.operational) {
    b.tool.nmt(c301::NmtCommand::kStart, c.node);
    b.run();
  }
  em::Node& n = c.node == 8 ? static_cast<em::Node&>(b.sensor) : static_cast<em::Node&>(b.drive);
  const std::int64_t before = n.value(c.index, c.sub);
  const SdoResult r = c.upload ? b.read(c.node, c.index, c.sub) : b.write(c.node, c.index, c.sub, c.value, c.size);
  ASSERT_TRUE(r.answered);
  EXPECT_EQ(r.abort, c.abort) << std::hex << "got 0x" << r.abort << ": " << c301::sdo_abort_name(r.abort);
  if (c.abort != 0 && !c.upload) {
    EXPECT_EQ(n.value(c.index, c.sub), before);  // a refused write changes nothing
  }
}

INSTANTIATE_TEST_SUITE_P(EmuTable22, EmulatedSdoAbort, ::testing::ValuesIn(kSdoCases),
                         [](const ::testing::TestParamInfo<SdoCase>& i) {
                           std::string s = i.param.name;
                           for (char& ch : s) {
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           }
                           return s + "_" + std::to_string(i.index);
                         });

TEST(EmulatedSdo, ProtocolLevelAborts) {
  Bench b;
  can::Frame f{};
  f.id = 0x603;
  f.len = 8;
  f.data = {0x21, 0x40, 0x60, 0x00, 0x04, 0, 0, 0};  // initiate download, not expedited (segmented)
  EXPECT_EQ(b.exchange(f).abort, 0x06010000u);
  f.data = {0xC0, 0x40, 0x60, 0x00, 0, 0, 0, 0};  // ccs 6: block download: not supported
  EXPECT_EQ(b.exchange(f).abort, 0x05040001u);
  f.data = {0x22, 0x17, 0x10, 0x00, 0x05, 0x00, 0x00, 0x00};  // expedited, size not indicated: fits
  EXPECT_EQ(b.exchange(f).abort, 0u);
  EXPECT_EQ(b.drive.value(0x1017, 0), 5);
  f.data = {0x22, 0x17, 0x10, 0x00, 0x05, 0x00, 0x01, 0x00};  // 3 bytes of data for an UNSIGNED16
  EXPECT_EQ(b.exchange(f).abort, 0x06070010u);
  f.len = 4;  // not an SDO frame: no answer
  EXPECT_FALSE(b.exchange(f).answered);
  const SdoResult up = b.read(3, 0x6076, 0);
  EXPECT_EQ(up.value, 176000u);
}

TEST(EmulatedSdo, PdoMappingOnlyByTheStandardSequence) {
  Bench b;
  // Entry while sub 0 != 0 after disabling the PDO: refused; the sequence works.
  EXPECT_EQ(b.write(3, 0x1A01, 1, 0x60640020, 4).abort, 0u);  // TPDO2 is invalid by default, count 0
  EXPECT_EQ(b.write(3, 0x1A01, 0, 1, 1).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1A01, 2, 0x606C0020, 4).abort, 0x08000022u);  // mapping enabled (sub 0 = 1)
  EXPECT_EQ(b.write(3, 0x1A01, 0, 0, 1).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1A01, 2, 0x60760020, 4).abort, 0x06040041u);  // rated torque: not mappable
  EXPECT_EQ(b.write(3, 0x1A01, 2, 0x60400020, 4).abort, 0x06040041u);  // wrong length
  EXPECT_EQ(b.write(3, 0x1601, 1, 0x60410010, 4).abort, 0x06040041u);  // statusword into an RPDO
  EXPECT_EQ(b.write(3, 0x1A01, 1, 0x70000020, 4).abort, 0x06020000u);  // no such object
  EXPECT_EQ(b.write(3, 0x1A01, 2, 0x606C0020, 4).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1A01, 3, 0x60640020, 4).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1A01, 0, 3, 1).abort, 0x06040042u);  // 96 bits
  EXPECT_EQ(b.write(3, 0x1A01, 0, 9, 1).abort, 0x06090031u);
  EXPECT_EQ(b.write(3, 0x1A01, 0, 2, 1).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1801, 1, 0x40000283, 4).abort, 0u);  // valid
  EXPECT_EQ(b.write(3, 0x1A01, 0, 0, 1).abort, 0x08000022u);  // valid: mapping frozen
  b.plant.q[2] = 0.5;
  b.plant.qd[2] = -0.25;
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  b.tool.sync();
  b.run();
  ASSERT_TRUE(b.tool.last(0x283).has_value());
  const can::Frame f = *b.tool.last(0x283);
  ASSERT_EQ(f.len, 8);
  const double k = b.drive.increments_per_rad();
  EXPECT_EQ(static_cast<std::int32_t>(le32(f, 0)), static_cast<std::int32_t>(std::lround(0.5 * k)));    // 0x6064
  EXPECT_EQ(static_cast<std::int32_t>(le32(f, 4)), static_cast<std::int32_t>(std::lround(-0.25 * k)));  // 0x606C
}

// The drive applies the target torque object its RPDOs map (0x6071 or 0x2071): with both
// mapped it could not tell which one the master means, so the second one's mapping is
// refused (0x06040043 general parameter incompatibility) and left unchanged.
TEST(EmulatedSdo, OneTargetTorqueObjectInTheRpdos) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x1400, 1, 0x80000203, 4).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1600, 0, 0, 1).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1600, 1, 0x60400010, 4).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1600, 2, 0x60710010, 4).abort, 0u);
  ASSERT_EQ(b.write(3, 0x1600, 3, 0x20710020, 4).abort, 0u);  // an entry alone is not checked
  EXPECT_EQ(b.write(3, 0x1600, 0, 3, 1).abort, 0x06040043u);  // both in one RPDO (64 bits: fits)
  EXPECT_EQ(b.drive.value(0x1600, 0), 0);
  EXPECT_EQ(b.write(3, 0x1600, 0, 2, 1).abort, 0u);  // controlword + 0x6071
  // RPDO2 (invalid by default) with 0x2071 while RPDO1 maps 0x6071.
  ASSERT_EQ(b.write(3, 0x1601, 1, 0x20710020, 4).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1601, 0, 1, 1).abort, 0x06040043u);
  EXPECT_EQ(b.drive.value(0x1601, 0), 0);
  ASSERT_EQ(b.write(3, 0x1600, 0, 1, 1).abort, 0u);  // RPDO1: controlword only
  EXPECT_EQ(b.write(3, 0x1601, 0, 1, 1).abort, 0u);
  // ... and now 0x6071 back into RPDO1 is the second one.
  EXPECT_EQ(b.write(3, 0x1600, 0, 2, 1).abort, 0x06040043u);
  EXPECT_EQ(b.drive.value(0x1600, 0), 1);
  // 0x2077 is read-only: not in an RPDO; in a TPDO only at its 32 bits.
  ASSERT_EQ(b.write(3, 0x1600, 0, 0, 1).abort, 0u);
  EXPECT_EQ(b.write(3, 0x1600, 2, 0x20770020, 4).abort, 0x06040041u);
  EXPECT_EQ(b.write(3, 0x1A01, 1, 0x20770010, 4).abort, 0x06040041u);
  EXPECT_EQ(b.write(3, 0x1A01, 1, 0x20770020, 4).abort, 0u);
}

// ------------------------------------------------------------------ CiA 402 device control
namespace {
struct CwCase {
  const char* name;
  std::vector<std::uint16_t> path;  // controlwords that bring the drive to the start state
  std::uint16_t cw;
  DriveState expected;
  bool refused;
};
const CwCase kCwCases[] = {
    {"enable operation from switch on disabled", {}, 0x000F, DriveState::kSwitchOnDisabled, true},
    {"switch on from switch on disabled", {}, 0x0007, DriveState::kSwitchOnDisabled, true},
    {"shutdown from switch on disabled", {}, 0x0006, DriveState::kReadyToSwitchOn, false},
    {"switch on from ready", {0x0006}, 0x0007, DriveState::kSwitchedOn, false},
    {"enable operation from switched on", {0x0006, 0x0007}, 0x000F, DriveState::kOperationEnabled, false},
    {"shutdown from operation enabled", {0x0006, 0x0007, 0x000F}, 0x0006, DriveState::kReadyToSwitchOn, false},
    // Transition 11, then 12 once the (zero-length, DriveConfig::quick_stop_ramp_ns) ramp
    // is over, with time, without SYNC (Conformance.QuickStopRampTakesItsTime).
    {"quick stop from operation enabled", {0x0006, 0x0007, 0x000F}, 0x0002, DriveState::kSwitchOnDisabled, false},
    {"fault reset without a fault", {0x0006}, 0x0080, DriveState::kReadyToSwitchOn, true},
};
}  // namespace

class ControlwordCase : public ::testing::TestWithParam<CwCase> {};

TEST_P(ControlwordCase, FollowsCia402AndRefusesOutOfOrder) {
  const CwCase& c = GetParam();
  Bench b;
  ASSERT_EQ(b.write(3, 0x6060, 0, 10, 1).abort, 0u);
  for (std::uint16_t cw : c.path) ASSERT_EQ(b.write(3, 0x6040, 0, cw, 2).abort, 0u);
  const std::uint32_t refused = b.drive.refused_commands();
  ASSERT_EQ(b.write(3, 0x6040, 0, c.cw, 2).abort, 0u);  // an SDO write is accepted; the state machine decides
  EXPECT_EQ(b.drive.state(), c.expected);
  EXPECT_EQ(b.drive.refused_commands() - refused, c.refused ? 1u : 0u);
  EXPECT_EQ(c402::decode_statusword(static_cast<std::uint16_t>(b.read(3, 0x6041, 0).value)), c.expected);
}

INSTANTIATE_TEST_SUITE_P(EmuCia402, ControlwordCase, ::testing::ValuesIn(kCwCases),
                         [](const ::testing::TestParamInfo<CwCase>& i) { return "row" + std::to_string(i.index); });

namespace {
struct TorqueCase {
  const char* name;
  std::vector<std::uint16_t> path;
  std::int8_t mode;
  bool inject_fault;
  bool torque;
};
const TorqueCase kTorqueCases[] = {
    {"switch on disabled", {}, 10, false, false},
    {"ready to switch on", {0x06}, 10, false, false},
    {"switched on", {0x06, 0x07}, 10, false, false},
    {"operation enabled, cst", {0x06, 0x07, 0x0F}, 10, false, true},
    {"operation enabled, no mode", {0x06, 0x07, 0x0F}, 0, false, false},
    {"quick stop active", {0x06, 0x07, 0x0F, 0x02}, 10, false, false},
    {"fault", {0x06, 0x07, 0x0F}, 10, true, false},
};
}  // namespace

class TorqueGate : public ::testing::TestWithParam<TorqueCase> {};

TEST_P(TorqueGate, OnlyInOperationEnabledAndCst) {
  const TorqueCase& c = GetParam();
  Bench b;
  ASSERT_EQ(b.write(3, 0x6060, 0, static_cast<std::uint8_t>(c.mode), 1).abort, 0u);
  ASSERT_EQ(b.write(3, 0x6071, 0, 100, 2).abort, 0u);  // 10 % of rated
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  for (std::uint16_t cw : c.path) ASSERT_EQ(b.write(3, 0x6040, 0, cw, 2).abort, 0u);
  if (c.inject_fault) b.drive.inject_over_temperature();
  for (int i = 0; i < 2; ++i) {
    b.tool.sync();
    b.run();
  }
  EXPECT_DOUBLE_EQ(b.drive.applied_torque(), c.torque ? 17.6 : 0.0) << c.name;
  EXPECT_DOUBLE_EQ(b.plant.applied[2], c.torque ? 17.6 : 0.0) << c.name;
}

INSTANTIATE_TEST_SUITE_P(EmuCia402, TorqueGate, ::testing::ValuesIn(kTorqueCases),
                         [](const ::testing::TestParamInfo<TorqueCase>& i) { return "row" + std::to_string(i.index); });

TEST(EmulatedDrive, RpdoActsAtTheNextSyncOnly) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x6060, 0, 10, 1).abort, 0u);
  // RPDO1: controlword + target torque, by the standard sequence.
  const std::pair<std::uint16_t, std::pair<std::uint8_t, std::pair<std::uint32_t, std::uint8_t>>> seq[] = {
      {0x1400, {1, {0x80000203, 4}}}, {0x1600, {0, {0, 1}}}, {0x1600, {1, {0x60400010, 4}}},
      {0x1600, {2, {0x60710010, 4}}}, {0x1600, {0, {2, 1}}}, {0x1400, {1, {0x00000203, 4}}}};
  for (const auto& s : seq) ASSERT_EQ(b.write(3, s.first, s.second.first, s.second.second.first, s.second.second.second).abort, 0u);
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  auto rpdo = [&](std::uint16_t cw, std::int16_t pm) {
    can::Frame f{};
    f.id = 0x203;
    f.len = 4;
    f.data[0] = static_cast<std::uint8_t>(cw);
    f.data[1] = static_cast<std::uint8_t>(cw >> 8);
    f.data[2] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(pm));
    f.data[3] = static_cast<std::uint8_t>(static_cast<std::uint16_t>(pm) >> 8);
    b.tool.send(f);
  };
  for (const std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
    rpdo(cw, 0);
    b.tool.sync();
    b.run();
  }
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  rpdo(0x0F, 250);
  b.run();
  EXPECT_EQ(b.drive.applied_torque(), 0.0);  // received, not yet applied
  b.tool.sync();
  b.run();
  EXPECT_DOUBLE_EQ(b.drive.applied_torque(), 44.0);  // 250 per mille of 176 N m, at the SYNC
  // Wrong length: not processed, EMCY 0x8210.
  can::Frame f{};
  f.id = 0x203;
  f.len = 2;
  b.tool.send(f);
  b.run();
  ASSERT_TRUE(b.tool.last(0x083).has_value());
  EXPECT_EQ(b.tool.last(0x083)->data[0], 0x10);
  EXPECT_EQ(b.tool.last(0x083)->data[1], 0x82);
  EXPECT_EQ(b.drive.pdo_length_errors(), 1u);
}

// 0x2071 (INTEGER32, 0.1 mN m) mapped into RPDO1 instead of 0x6071: applied at the SYNC
// like 0x6071, clamped by 0x6072, reported in 0x2077; 0x6071 is then ignored; a reset of
// the communication restores the default mapping and with it 0x6071.
TEST(EmulatedDrive, ManufacturerTargetTorqueInTenthMilliNewtonMetre) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x6060, 0, 10, 1).abort, 0u);
  map_rpdo1(b, {0x60400010, 0x20710020});
  ASSERT_EQ(b.write(3, 0x6071, 0, 500, 2).abort, 0u);  // accepted, but not the mapped target
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  auto rpdo = [&](std::uint16_t cw, std::int32_t fine, std::uint8_t len = 6) {
    can::Frame f{};
    f.id = 0x203;
    f.len = len;
    const auto u = static_cast<std::uint32_t>(fine);
    f.data[0] = static_cast<std::uint8_t>(cw);
    f.data[1] = static_cast<std::uint8_t>(cw >> 8);
    for (std::size_t i = 0; i < 4; ++i) f.data[2 + i] = static_cast<std::uint8_t>(u >> (8 * i));
    b.tool.send(f);
    b.tool.sync();
    b.run();
  };
  for (const std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}})
    rpdo(cw, 0);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  rpdo(0x0F, 123457);
  EXPECT_DOUBLE_EQ(b.drive.applied_torque(), 12.3457);  // 0.1 mN m resolution
  EXPECT_EQ(b.read(3, 0x6041, 0).value & 0x0800u, 0u);  // not limited
  rpdo(0x0F, -123457);
  EXPECT_DOUBLE_EQ(b.drive.applied_torque(), -12.3457);
  // Torque actual of the previous SYNC's torque: 0x2077 exact, 0x6077 in per mille.
  EXPECT_EQ(static_cast<std::int32_t>(b.read(3, 0x2077, 0).value), 123457);
  EXPECT_EQ(b.read(3, 0x6077, 0).value, 70u);  // 12.3457 / 0.176 = 70.1
  // Max torque 0x6072 = 50 per mille of 176 N m = 8.8 N m: the RPDO cannot be refused,
  // it is clamped (internal limit, bit 11); an SDO write beyond it is refused.
  ASSERT_EQ(b.write(3, 0x6072, 0, 50, 2).abort, 0u);
  rpdo(0x0F, 123457);
  EXPECT_DOUBLE_EQ(b.drive.applied_torque(), 8.8);
  EXPECT_NE(b.read(3, 0x6041, 0).value & 0x0800u, 0u);
  EXPECT_EQ(b.write(3, 0x2071, 0, 88001, 4).abort, 0x06090031u);
  EXPECT_EQ(b.write(3, 0x2071, 0, 88000, 4).abort, 0u);
  // An RPDO of the per-mille layout's length is not processed (EMCY 0x8210, too short).
  const std::uint32_t errors = b.drive.pdo_length_errors();
  rpdo(0x0F, 1000, 4);
  EXPECT_EQ(b.drive.pdo_length_errors(), errors + 1);
  // Reset communication: RPDO1 back to the controlword only, so 0x6071 applies again
  // (6 per mille of 176 N m = 1.056 N m); 0x2071 keeps its last value, unused.
  b.tool.nmt(c301::NmtCommand::kResetCommunication, 3);
  b.run();
  ASSERT_EQ(b.write(3, 0x6072, 0, 1000, 2).abort, 0u);
  ASSERT_EQ(b.write(3, 0x6071, 0, 6, 2).abort, 0u);
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  for (std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) {
    ASSERT_EQ(b.write(3, 0x6040, 0, cw, 2).abort, 0u);
  }
  b.tool.sync();
  b.run();
  EXPECT_DOUBLE_EQ(b.drive.applied_torque(), 6 * 0.176);
}

TEST(EmulatedDrive, AbortConnectionOnLeavingOperational) {
  Bench b;
  ASSERT_EQ(b.write(3, 0x6060, 0, 10, 1).abort, 0u);
  b.tool.nmt(c301::NmtCommand::kStart, 3);
  b.run();
  for (const std::uint16_t cw : {std::uint16_t{0x06}, std::uint16_t{0x07}, std::uint16_t{0x0F}}) ASSERT_EQ(b.write(3, 0x6040, 0, cw, 2).abort, 0u);
  ASSERT_EQ(b.drive.state(), DriveState::kOperationEnabled);
  b.tool.nmt(c301::NmtCommand::kEnterPreOperational, 3);
  b.run();
  EXPECT_EQ(b.drive.state(), DriveState::kSwitchOnDisabled);  // 0x6007 = 2: disable voltage
  EXPECT_EQ(b.drive.applied_torque(), 0.0);
}

TEST(EmulatedSensor, TpdosAtEverySyncInMilliNewton) {
  Bench b;
  b.force.force = {1.2345, -600.0, std::numeric_limits<double>::quiet_NaN()};
  b.tool.sync();
  b.run();
  EXPECT_FALSE(b.tool.last(0x188).has_value());  // pre-operational: no PDOs
  b.tool.nmt(c301::NmtCommand::kStart, 8);
  b.run();
  b.tool.sync();
  b.run();
  ASSERT_TRUE(b.tool.last(0x188).has_value());
  ASSERT_TRUE(b.tool.last(0x288).has_value());
  const can::Frame t1 = *b.tool.last(0x188), t2 = *b.tool.last(0x288);
  EXPECT_EQ(t1.len, 8);
  EXPECT_EQ(t2.len, 5);
  EXPECT_EQ(static_cast<std::int32_t>(le32(t1, 0)), 1235);
  EXPECT_EQ(static_cast<std::int32_t>(le32(t1, 4)), -500000);  // saturated at the 500 N range
  EXPECT_EQ(static_cast<std::int32_t>(le32(t2, 0)), 0);        // not finite -> 0
  EXPECT_EQ(t2.data[4], 0x03);                                 // saturated | not finite
}

TEST(EmulatedDrive, HeartbeatPeriodFrom0x1017) {
  Bench b;
  const std::size_t before = b.tool.count(0x703);
  ASSERT_EQ(b.write(3, 0x1017, 0, 2, 2).abort, 0u);  // 2 ms; run() advances 0.25 ms per call
  for (int i = 0; i < 40; ++i) b.run();              // 10 ms
  const std::size_t n = b.tool.count(0x703) - before;
  EXPECT_GE(n, 4u);
  EXPECT_LE(n, 6u);
  EXPECT_EQ(b.tool.last(0x703)->data[0], 0x7F);
}

// ------------------------------------------------------------------ with the hal facade
class EmulatedWithJointDrivesBoth : public ::testing::TestWithParam<hal::TorqueObject> {};

TEST_P(EmulatedWithJointDrivesBoth, LifecycleHundredCyclesOneCycleDelayAndScaling) {
  const hal::TorqueObject obj = GetParam();
  Rig r(obj);
  r.tool.nmt(c301::NmtCommand::kStart, 8);  // the sensor is not the facade's
  r.bring_up();
  for (std::size_t j = 0; j < hal::kJointCount; ++j) {
    EXPECT_EQ(r.drives[j]->state(), DriveState::kOperationEnabled);
    EXPECT_EQ(r.drives[j]->nmt(), c301::NmtState::kOperational);
    EXPECT_EQ(r.drives[j]->value(0x6061, 0), 10);
  }
  r.force.force = {1.0, 2.0, -30.0};
  std::vector<std::array<double, hal::kJointCount>> sent;
  double worst = 0.0;  // |applied - commanded|
  for (int k = 0; k < 100; ++k) {
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      r.torque[j] = commanded(k, j);
      r.plant.q[j] = 0.3 * std::cos(0.01 * k + static_cast<double>(j)) - 0.1;
      r.plant.qd[j] = 0.7 * std::sin(0.02 * k - static_cast<double>(j));
    }
    const std::array<double, hal::kJointCount> q_sampled = r.plant.q, qd_sampled = r.plant.qd;
    ASSERT_EQ(r.cycle(), hal::Status::kOk) << k;
    sent.push_back(r.torque);
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      // Written in cycle k (RPDO before this cycle's SYNC) -> acting from this SYNC on.
      EXPECT_DOUBLE_EQ(r.plant.applied[j], quantized(sent[static_cast<std::size_t>(k)][j], obj))
          << k << " " << j;
      worst = std::max(worst, std::abs(r.plant.applied[j] - sent[static_cast<std::size_t>(k)][j]));
    }
    // What the next read() sees: sampled at this SYNC, before the new torque was applied.
    (void)r.bus.deliver(r.now + kMs / 2);
    hal::JointFeedback fb{};
    ASSERT_EQ(r.jd.read(r.now + kMs / 2, fb), hal::Status::kOk);
    ASSERT_EQ(fb.fresh, 0x7F) << k;
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      const double res = 1.0 / r.drives[j]->increments_per_rad();
      EXPECT_NEAR(fb.q[j], q_sampled[j], 0.5 * res + 1e-12) << k << " " << j;
      EXPECT_NEAR(fb.qd[j], qd_sampled[j], 0.5 * res + 1e-12) << k << " " << j;
      const double prev = k == 0 ? 0.0 : quantized(sent[static_cast<std::size_t>(k - 1)][j], obj);
      EXPECT_NEAR(fb.tau[j], prev, 1e-9) << k << " " << j;  // torque actual lags by one SYNC
      EXPECT_EQ(fb.drive[j], DriveState::kOperationEnabled);
    }
    EXPECT_EQ(r.jd.state(), DrivesState::kActive);
  }
  // The sensor's TPDOs went out with every SYNC.
  ASSERT_TRUE(r.tool.last(0x288).has_value());
  EXPECT_EQ(static_cast<std::int32_t>(le32(*r.tool.last(0x288), 0)), -30000);
  EXPECT_GE(r.tool.count(0x188), 100u);
  ASSERT_EQ(r.jd.deactivate(r.now), hal::Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 40));
  for (std::size_t j = 0; j < hal::kJointCount; ++j) {
    EXPECT_EQ(r.drives[j]->state(), DriveState::kSwitchOnDisabled);
    EXPECT_EQ(r.plant.applied[j], 0.0);
  }
  // The drives apply the object the facade mapped: the fine one resolves the commanded
  // torque to 0.05 mN m, per mille only to 0.088 N m (half of 0.176 N m).
  const double half_step = obj == hal::TorqueObject::kTargetTorqueFine ? 0.5e-4 : 0.5 * 0.176;
  EXPECT_LE(worst, half_step + 1e-12);
  EXPECT_GT(worst, 0.5 * half_step);  // the torques do probe the step
}

INSTANTIATE_TEST_SUITE_P(TorqueObjects, EmulatedWithJointDrivesBoth,
                         ::testing::Values(hal::TorqueObject::kTargetTorquePerMille,
                                           hal::TorqueObject::kTargetTorqueFine),
                         [](const ::testing::TestParamInfo<hal::TorqueObject>& i) {
                           return i.param == hal::TorqueObject::kTargetTorqueFine
                                      ? "fine_0x2071"
                                      : "per_mille_0x6071";
                         });

TEST(EmulatedWithJointDrives, MappingRefusedInOperational) {
  Rig r;
  r.bring_up();
  for (std::uint8_t node = 1; node <= 7; ++node) {
    can::Frame f{};
    ASSERT_EQ(c301::encode_download_request(node, 0x1A00, 0, 0, 1, f), hal::Status::kOk);
    r.tool.send(f);
    ASSERT_EQ(c301::encode_download_request(node, 0x1800, 1, 0xC0000180u + node, 4, f), hal::Status::kOk);
    r.tool.send(f);
    (void)r.cycle();
  }
  (void)r.cycle();
  for (std::uint8_t node = 1; node <= 7; ++node) {
    std::size_t aborts = 0;
    for (const can::Frame& f : r.tool.rx) {
      if (f.id == 0x580u + node && f.data[0] == 0x80) {
        EXPECT_EQ(le32(f, 4), 0x08000022u);
        ++aborts;
      }
    }
    EXPECT_EQ(aborts, 2u) << static_cast<int>(node);
  }
  EXPECT_EQ(r.jd.state(), DrivesState::kActive);  // the PDOs kept running
}

// A drive that boots while the master listens: its heartbeat producer (0x1017, default 0)
// is only configured at the end of its SDO steps, so a boot-up message must not start
// the facade's heartbeat monitoring, or the later drives time out during configure()
// (found here, fixed in hal HeartbeatConsumer::on_frame).
TEST(EmulatedWithJointDrives, BootUpWhileTheMasterListens) {
  Rig r;
  ASSERT_EQ(r.jd.init(*r.master, r.config()), hal::Status::kOk);
  for (auto& d : r.drives) d->power_on(r.now);  // boot-up messages reach the facade
  ASSERT_EQ(r.jd.configure(r.now), hal::Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 600)) << static_cast<int>(r.jd.error());
  ASSERT_EQ(r.jd.activate(r.now), hal::Status::kOk);
  EXPECT_TRUE(r.run_until(DrivesState::kActive, 40)) << static_cast<int>(r.jd.error());  // today: kHeartbeatLost
}

// NMT stop of one drive while active: it keeps its heartbeat (state 0x04) but sends no
// TPDO and ignores the RPDOs; the facade checks neither, so it stays kActive on the last
// statusword. Disabled until the hal detects it (docs/hal.md "Findings", item 2).
// A node stopped by another master keeps its heartbeat (state 0x04) but sends no PDOs:
// the facade reports it from the first heartbeat after the stop (20 ms producer time),
// and the stale-data ladder of the firmware covers the cycles before (joints_fresh).
TEST(EmulatedWithJointDrives, NmtStoppedDriveIsDetected) {
  Rig r;
  r.bring_up();
  r.tool.nmt(c301::NmtCommand::kStop, 3);
  int cycles = 0;
  bool stale_seen = false;
  for (; cycles < 50 && r.jd.state() == DrivesState::kActive; ++cycles) {
    (void)r.cycle();
    if ((r.fb.fresh & 0x04) == 0) stale_seen = true;
  }
  EXPECT_EQ(r.drives[2]->nmt(), c301::NmtState::kStopped);
  EXPECT_TRUE(stale_seen);  // no TPDOs from joint 3: not fresh
  EXPECT_EQ(r.fb.fresh & 0x7B, 0x7B);  // the others are
  ASSERT_EQ(r.jd.state(), DrivesState::kError);
  EXPECT_EQ(r.jd.error(), hal::DrivesError::kNodeNotOperational);
  EXPECT_EQ(r.jd.error_joint(), 2u);
  EXPECT_LE(cycles, 22);  // within one heartbeat period (20 ms) and the cycle it lands in
}

// The sensor stopped the same way: reported as the sensor slot.
TEST(EmulatedWithJointDrives, NmtStoppedSensorIsDetected) {
  Rig r;
  r.bring_up();
  r.tool.nmt(c301::NmtCommand::kStop, 8);
  ASSERT_TRUE(r.run_until(DrivesState::kError, 50));
  EXPECT_EQ(r.jd.error(), hal::DrivesError::kNodeNotOperational);
  EXPECT_EQ(r.jd.error_joint(), hal::kSensorSlot);
  EXPECT_FALSE(r.fb.force_fresh);
}

// Only TPDO2 (velocity, and torque actual with the fine object) lost: the joint is
// stale, not fresh with an old velocity.
TEST(EmulatedWithJointDrives, LostTpdo2MakesTheJointStale) {
  Rig r;
  r.bring_up();
  hal::can::FaultRule rule{};
  rule.kind = hal::can::FaultKind::kDrop;
  rule.id = 0x285;
  rule.nth = 0;
  ASSERT_EQ(r.bus.add_fault(rule), hal::Status::kOk);
  (void)r.cycle();
  (void)r.cycle();
  EXPECT_EQ(r.fb.fresh, 0x7F & ~0x10);
  EXPECT_TRUE(r.fb.force_fresh);
  r.bus.clear_faults();
  (void)r.cycle();
  (void)r.cycle();
  EXPECT_EQ(r.fb.fresh, 0x7F);
}

// The facade reads the force sensor: its TPDOs in N with the configured scaling.
TEST(EmulatedWithJointDrives, FacadeReadsTheForceSensor) {
  Rig r;
  r.force.force = {1.2344, -20.5, 300.0};
  r.bring_up();
  (void)r.cycle();
  (void)r.cycle();
  ASSERT_TRUE(r.fb.force_fresh);
  EXPECT_NEAR(r.fb.tip_force[0], 1.2344, 0.5e-3);  // INTEGER32 mN
  EXPECT_NEAR(r.fb.tip_force[1], -20.5, 0.5e-3);
  EXPECT_NEAR(r.fb.tip_force[2], 300.0, 0.5e-3);
  EXPECT_EQ(r.fb.sensor_status, 0);
}

// A node answering 0x1000 with another profile is refused before any write.
TEST(EmulatedWithJointDrives, WrongDeviceTypeIsRefused) {
  Rig r;
  hal::JointDrivesConfig c = r.config();
  c.node[6] = 8;         // the sensor (CiA 404) where a drive is expected ...
  c.sensor.node = 0;     // ... and no sensor
  ASSERT_EQ(r.jd.init(*r.master, c), hal::Status::kOk);
  ASSERT_EQ(r.jd.configure(r.now), hal::Status::kOk);
  ASSERT_TRUE(r.run_until(DrivesState::kError, 600));
  EXPECT_EQ(r.jd.error(), hal::DrivesError::kWrongDevice);
  EXPECT_EQ(r.jd.error_joint(), 6u);
  EXPECT_EQ(r.sensor->value(0x1017, 0), 0);  // nothing was written to it
}

// Frames the facade cannot use are counted by reason, not dropped silently.
TEST(EmulatedWithJointDrives, IgnoredFramesAreCounted) {
  Rig r;
  r.bring_up();
  const hal::FacadeCounters before = r.jd.counters();
  can::Frame f{};
  f.id = 0x185;  // TPDO1 of joint 5, one byte short
  f.len = 5;
  r.tool.send(f);
  f.id = 0x1A0;  // TPDO1 of node 32: not ours
  f.len = 8;
  r.tool.send(f);
  f.id = 0x705;  // heartbeat with two bytes
  f.len = 2;
  r.tool.send(f);
  (void)r.cycle();
  const hal::FacadeCounters& after = r.jd.counters();
  EXPECT_EQ(after.malformed - before.malformed, 2u);
  EXPECT_EQ(after.unknown_id - before.unknown_id, 1u);
}

TEST(EmulatedWithJointDrives, HeartbeatTimeoutWhenADriveStops) {
  Rig r;
  r.bring_up();
  r.drives[2]->power_off();
  ASSERT_TRUE(r.run_until(DrivesState::kError, 200));
  EXPECT_EQ(r.jd.error(), hal::DrivesError::kHeartbeatLost);
  EXPECT_EQ(r.jd.error_joint(), 2u);
  // 20 ms heartbeat, 100 ms consumer timeout: detected after ~100-120 ms.
}

namespace {
struct FaultCase {
  const char* name;
  std::uint16_t code;
  std::uint8_t register_bits;
  bool by_sdo;
};
const FaultCase kFaults[] = {
    {"over-temperature", 0x4310, 0x09, false},
    {"following error", 0x8611, 0x21, false},
    {"over-current by SDO 0x2002", 0x2310, 0x03, true},
};
}  // namespace

class FaultCaseTest : public ::testing::TestWithParam<FaultCase> {};

TEST_P(FaultCaseTest, EmcyStatuswordAndDriveLeavesOperationEnabled) {
  const FaultCase& c = GetParam();
  Rig r;
  r.bring_up();
  r.torque.fill(5.0);
  (void)r.cycle();
  EXPECT_NE(r.plant.applied[4], 0.0);
  if (c.by_sdo) {
    can::Frame f{};
    ASSERT_EQ(c301::encode_download_request(5, 0x2002, 0, c.code, 2, f), hal::Status::kOk);
    r.tool.send(f);
  } else if (c.code == 0x4310) {
    r.drives[4]->inject_over_temperature();
  } else {
    r.drives[4]->inject_following_error();
  }
  for (int i = 0; i < 4; ++i) (void)r.cycle();
  EXPECT_EQ(r.plant.applied[4], 0.0);
  EXPECT_EQ(r.drives[4]->state(), DriveState::kFault);
  EXPECT_EQ(r.jd.state(), DrivesState::kError);
  EXPECT_EQ(r.jd.error(), hal::DrivesError::kDriveFault);
  EXPECT_EQ(r.jd.error_joint(), 4u);
  EXPECT_EQ(r.fb.drive[4], DriveState::kFault);
  EXPECT_TRUE(r.jd.emcy().in_error(5));
  EXPECT_EQ(r.jd.emcy().last(5).code, c.code);
  EXPECT_EQ(r.jd.emcy().last(5).error_register, c.register_bits);
  EXPECT_EQ(r.drives[4]->value(0x603F, 0), c.code);
  for (std::size_t j = 0; j < hal::kJointCount; ++j) EXPECT_EQ(r.plant.applied[j], 0.0) << j;  // master: zero torque
  // The cause persists: a fault reset is refused.
  ASSERT_EQ(r.jd.deactivate(r.now), hal::Status::kOk);
  for (int i = 0; i < 10; ++i) (void)r.cycle();
  EXPECT_EQ(r.drives[4]->state(), DriveState::kFault);
  // Cause removed: the reset goes through, EMCY "error reset" follows.
  r.drives[4]->clear_fault_condition();
  ASSERT_TRUE(r.run_until(DrivesState::kInactive, 40)) << static_cast<int>(r.jd.state());
  EXPECT_EQ(r.drives[4]->state(), DriveState::kSwitchOnDisabled);
  EXPECT_FALSE(r.jd.emcy().in_error(5));
  EXPECT_EQ(r.drives[4]->value(0x1001, 0), 0);
}

INSTANTIATE_TEST_SUITE_P(EmuFaults, FaultCaseTest, ::testing::ValuesIn(kFaults),
                         [](const ::testing::TestParamInfo<FaultCase>& i) { return "row" + std::to_string(i.index); });

// ------------------------------------------------------------------ docs/hal.md
namespace {
std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" `");
  const auto e = s.find_last_not_of(" `");
  return b == std::string::npos ? std::string{} : s.substr(b, e - b + 1);
}
// Rows "| 0xIIII | sub | TYPE | access | PDO | default | ..." of the table after `heading`.
std::vector<std::vector<std::string>> doc_rows(const std::string& heading) {
  std::ifstream in(LWRCTL_HAL_DOC);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (line.rfind("### ", 0) == 0) in_section = line.find(heading) != std::string::npos;
    if (!in_section || line.rfind("| 0x", 0) != 0) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line.substr(1));
    std::string cell;
    while (std::getline(ss, cell, '|')) cells.push_back(trim(cell));
    rows.push_back(cells);
  }
  return rows;
}
std::string hex(std::int64_t v, int width) {
  std::ostringstream o;
  o << "0x" << std::uppercase << std::hex;
  o.width(width);
  o.fill('0');
  o << v;
  return o.str();
}
void expect_doc_matches(const em::Node& n, const std::string& heading) {
  const auto rows = doc_rows(heading);
  ASSERT_EQ(rows.size(), n.dictionary().size()) << heading;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const em::Object& o = n.dictionary()[i];
    const auto& c = rows[i];
    ASSERT_GE(c.size(), 6u);
    EXPECT_EQ(c[0], hex(o.def.index, 4)) << i;
    EXPECT_EQ(c[1], std::to_string(o.def.sub)) << c[0];
    EXPECT_EQ(c[2], em::to_string(o.def.type)) << c[0] << ":" << c[1];
    EXPECT_EQ(c[3], em::to_string(o.def.access)) << c[0] << ":" << c[1];
    EXPECT_EQ(c[4], o.def.mappable ? "yes" : "no") << c[0] << ":" << c[1];
    const std::string d = c[5];
    const std::int64_t v = d.rfind("0x", 0) == 0 ? std::stoll(d, nullptr, 16) : std::stoll(d);
    EXPECT_EQ(v, o.def.default_value) << c[0] << ":" << c[1];
  }
}
}  // namespace

TEST(EmulatedDocs, DictionariesMatchDocsHalMd) {
  em::HoldPlant plant;
  em::ConstantForce force;
  can::InprocBus bus;
  em::DriveConfig dc{};  // node 1, the defaults
  em::EmulatedDrive d(*bus.attach(), plant, dc);
  em::EmulatedForceSensor s(*bus.attach(), force, em::SensorConfig{});
  expect_doc_matches(d, "Drive object dictionary");
  expect_doc_matches(s, "Sensor object dictionary");
}

// Prints the dictionary tables in the docs/hal.md format (run with --gtest_also_run_disabled_tests).
TEST(EmulatedDocs, DISABLED_PrintTables) {
  em::HoldPlant plant;
  em::ConstantForce force;
  can::InprocBus bus;
  em::EmulatedDrive d(*bus.attach(), plant, em::DriveConfig{});
  em::EmulatedForceSensor s(*bus.attach(), force, em::SensorConfig{});
  for (const em::Node* n : {static_cast<const em::Node*>(&d), static_cast<const em::Node*>(&s)}) {
    std::printf("| index | sub | type | access | PDO | default | name |\n|---|---|---|---|---|---|---|\n");
    for (const em::Object& o : n->dictionary()) {
      const bool h = o.def.default_value > 255;
      std::printf("| %s | %u | %s | %s | %s | %s | %s |\n", hex(o.def.index, 4).c_str(), o.def.sub,
                  em::to_string(o.def.type), em::to_string(o.def.access), o.def.mappable ? "yes" : "no",
                  h ? hex(o.def.default_value, 1).c_str() : std::to_string(o.def.default_value).c_str(),
                  o.def.name.c_str());
    }
    std::printf("\n");
  }
}
