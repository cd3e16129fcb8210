// CiA 402 device control: every statusword classified, every controlword decoded,
// every (state, command) transition of the drive, the master's walk from every state,
// torque scaling.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "lwrctl/hal/cia402/objects.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::cia402;
using S = DriveState;
using C = Command;

namespace {
constexpr std::array<S, 8> kStates = {S::kNotReadyToSwitchOn, S::kSwitchOnDisabled, S::kReadyToSwitchOn,
                                      S::kSwitchedOn,         S::kOperationEnabled, S::kQuickStopActive,
                                      S::kFaultReactionActive, S::kFault};
constexpr std::array<C, 7> kCommands = {C::kNone,           C::kShutdown,  C::kSwitchOn,  C::kEnableOperation,
                                        C::kDisableVoltage, C::kQuickStop, C::kFaultReset};
int popcount16(unsigned v) {
  int n = 0;
  for (; v != 0; v &= v - 1) ++n;
  return n;
}
}  // namespace

TEST(Cia402Statusword, EveryPatternClassifiedByAtMostOneRow) {
  std::array<std::uint32_t, kDriveStateCount> count{};
  for (std::uint32_t sw = 0; sw <= 0xFFFF; ++sw) {
    int matches = 0;
    S matched = S::kUnknown;
    for (std::size_t r = 0; r < kStateCodingRows; ++r) {
      const StateCoding& row = state_coding_table()[r];
      if ((sw & row.mask) == row.value) {
        ++matches;
        matched = row.state;
      }
    }
    ASSERT_LE(matches, 1) << std::hex << sw;
    const S s = decode_statusword(static_cast<std::uint16_t>(sw));
    ASSERT_EQ(s, matched) << std::hex << sw;
    ++count[static_cast<std::size_t>(s)];
  }
  // Each row matches 2^(16 - bits in its mask) patterns: 0x4F has 5 bits, 0x6F 6.
  for (std::size_t r = 0; r < kStateCodingRows; ++r) {
    const StateCoding& row = state_coding_table()[r];
    EXPECT_EQ(count[static_cast<std::size_t>(row.state)], 1u << (16 - popcount16(row.mask))) << to_string(row.state);
  }
  EXPECT_EQ(count[static_cast<std::size_t>(S::kUnknown)], 65536u - 4u * 2048u - 4u * 1024u);
}

TEST(Cia402Statusword, CanonicalValuesPerStandard) {
  EXPECT_EQ(decode_statusword(0x0000), S::kNotReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0040), S::kSwitchOnDisabled);
  EXPECT_EQ(decode_statusword(0x0021), S::kReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0023), S::kSwitchedOn);
  EXPECT_EQ(decode_statusword(0x0027), S::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x0007), S::kQuickStopActive);
  EXPECT_EQ(decode_statusword(0x000F), S::kFaultReactionActive);
  EXPECT_EQ(decode_statusword(0x0008), S::kFault);
  EXPECT_EQ(decode_statusword(0x0637), S::kOperationEnabled);  // + voltage, remote, target reached
  EXPECT_EQ(decode_statusword(0x0001), S::kUnknown);           // ready bit without quick stop bit
  EXPECT_EQ(decode_statusword(0x0048), S::kUnknown);           // fault + switch on disabled
  for (S s : kStates) EXPECT_EQ(decode_statusword(encode_state(s)), s) << to_string(s);
  EXPECT_EQ(encode_state(S::kUnknown), 0);
}

TEST(Cia402Controlword, EveryPatternDecoded) {
  std::array<std::uint32_t, kCommandCount> count{};
  for (std::uint32_t cw = 0; cw <= 0xFFFF; ++cw) {
    for (std::uint16_t prev : {std::uint16_t{0x0000}, std::uint16_t{0x0080}}) {
      const C c = decode_controlword(static_cast<std::uint16_t>(cw), prev);
      ++count[static_cast<std::size_t>(c)];
      if ((cw & 0x80) != 0) {
        EXPECT_EQ(c, prev == 0 ? C::kFaultReset : C::kNone);
        continue;
      }
      // independent reading of the command coding table
      C expected;
      if ((cw & 0x02) == 0) expected = C::kDisableVoltage;
      else if ((cw & 0x04) == 0) expected = C::kQuickStop;
      else if ((cw & 0x01) == 0) expected = C::kShutdown;
      else if ((cw & 0x08) == 0) expected = C::kSwitchOn;
      else expected = C::kEnableOperation;
      ASSERT_EQ(c, expected) << std::hex << cw;
    }
  }
  EXPECT_EQ(count[static_cast<std::size_t>(C::kFaultReset)], 32768u);
  EXPECT_EQ(count[static_cast<std::size_t>(C::kNone)], 32768u);
  EXPECT_EQ(decode_controlword(controlword::kCmdShutdown, 0), C::kShutdown);
  EXPECT_EQ(decode_controlword(controlword::kCmdSwitchOn, 0), C::kSwitchOn);
  EXPECT_EQ(decode_controlword(controlword::kCmdEnableOperation, 0), C::kEnableOperation);
  EXPECT_EQ(decode_controlword(controlword::kCmdDisableVoltage, 0), C::kDisableVoltage);
  EXPECT_EQ(decode_controlword(controlword::kCmdQuickStop, 0), C::kQuickStop);
  EXPECT_EQ(decode_controlword(controlword::kCmdFaultReset, 0), C::kFaultReset);
}

TEST(Cia402Drive, EveryTransition) {
  // CiA 402-2 state machine figure, written out per transition number; every pair not
  // listed keeps the state.
  struct T {
    S from;
    C cmd;
    S to;
  };
  const T transitions[] = {
      {S::kSwitchOnDisabled, C::kShutdown, S::kReadyToSwitchOn},          // 2
      {S::kReadyToSwitchOn, C::kSwitchOn, S::kSwitchedOn},                // 3
      {S::kReadyToSwitchOn, C::kEnableOperation, S::kOperationEnabled},   // 3 + 4
      {S::kSwitchedOn, C::kEnableOperation, S::kOperationEnabled},        // 4
      {S::kOperationEnabled, C::kSwitchOn, S::kSwitchedOn},               // 5 (disable operation)
      {S::kSwitchedOn, C::kShutdown, S::kReadyToSwitchOn},                // 6
      {S::kReadyToSwitchOn, C::kDisableVoltage, S::kSwitchOnDisabled},    // 7
      {S::kReadyToSwitchOn, C::kQuickStop, S::kSwitchOnDisabled},         // 7
      {S::kOperationEnabled, C::kShutdown, S::kReadyToSwitchOn},          // 8
      {S::kOperationEnabled, C::kDisableVoltage, S::kSwitchOnDisabled},   // 9
      {S::kSwitchedOn, C::kDisableVoltage, S::kSwitchOnDisabled},         // 10
      {S::kSwitchedOn, C::kQuickStop, S::kSwitchOnDisabled},              // 10
      {S::kOperationEnabled, C::kQuickStop, S::kQuickStopActive},         // 11
      {S::kQuickStopActive, C::kDisableVoltage, S::kSwitchOnDisabled},    // 12
      {S::kFault, C::kFaultReset, S::kSwitchOnDisabled},                  // 15
  };
  int changed = 0;
  for (S s : kStates) {
    for (C c : kCommands) {
      S expected = s;
      for (const T& t : transitions) {
        if (t.from == s && t.cmd == c) expected = t.to;
      }
      EXPECT_EQ(drive_on_command(s, c), expected) << to_string(s) << " + " << to_string(c);
      if (expected != s) ++changed;
    }
  }
  EXPECT_EQ(changed, static_cast<int>(std::size(transitions)));
  // 16: quick stop active -> operation enabled only with quick stop option codes 5..8
  EXPECT_EQ(drive_on_command(S::kQuickStopActive, C::kEnableOperation, true), S::kOperationEnabled);
  EXPECT_EQ(drive_on_command(S::kQuickStopActive, C::kEnableOperation, false), S::kQuickStopActive);
  EXPECT_EQ(drive_on_command(S::kUnknown, C::kShutdown), S::kUnknown);
  EXPECT_EQ(drive_on_command(static_cast<S>(200), C::kShutdown), S::kUnknown);
}

TEST(Cia402Drive, EveryEvent) {
  for (S s : kStates) {
    EXPECT_EQ(drive_on_event(s, DriveEvent::kSelfTestDone), s == S::kNotReadyToSwitchOn ? S::kSwitchOnDisabled : s);
    EXPECT_EQ(drive_on_event(s, DriveEvent::kFault), s == S::kFault ? S::kFault : S::kFaultReactionActive);  // 13
    EXPECT_EQ(drive_on_event(s, DriveEvent::kFaultReactionDone), s == S::kFaultReactionActive ? S::kFault : s);  // 14
    EXPECT_EQ(drive_on_event(s, DriveEvent::kQuickStopDone), s == S::kQuickStopActive ? S::kSwitchOnDisabled : s);
  }
}

namespace {
// Puts an emulated drive into `target` through its own transitions.
DriveStateMachine drive_in(S target) {
  DriveStateMachine d;
  auto cw = [&](std::uint16_t w) { d.on_controlword(w); };
  if (target == S::kNotReadyToSwitchOn) return d;
  d.on_event(DriveEvent::kSelfTestDone);
  if (target == S::kFaultReactionActive || target == S::kFault) {
    d.on_event(DriveEvent::kFault);
    if (target == S::kFault) d.on_event(DriveEvent::kFaultReactionDone);
    return d;
  }
  if (target == S::kSwitchOnDisabled) return d;
  cw(0x06);
  if (target == S::kReadyToSwitchOn) return d;
  cw(0x07);
  if (target == S::kSwitchedOn) return d;
  cw(0x0F);
  if (target == S::kOperationEnabled) return d;
  cw(0x02);
  return d;  // quick stop active
}
}  // namespace

TEST(Cia402Master, WalksFromEveryStateToOperationEnabledAndBack) {
  for (S start : kStates) {
    DriveStateMachine d = drive_in(start);
    ASSERT_EQ(d.state(), start);
    std::uint16_t cw = 0x00;
    int cycles = 0;
    for (; cycles < 20 && decode_statusword(d.statusword()) != S::kOperationEnabled; ++cycles) {
      if (d.state() == S::kNotReadyToSwitchOn && cycles == 3) d.on_event(DriveEvent::kSelfTestDone);
      if (d.state() == S::kFaultReactionActive && cycles == 3) d.on_event(DriveEvent::kFaultReactionDone);
      cw = next_controlword(decode_statusword(d.statusword()), Target::kOperationEnabled, cw);
      d.on_controlword(cw);
    }
    EXPECT_EQ(d.state(), S::kOperationEnabled) << "from " << to_string(start);
    EXPECT_LE(cycles, 10) << "from " << to_string(start);
    // and down again, via the controlled transitions 5 -> 6 -> 7
    std::array<S, 4> path{};
    std::size_t k = 0;
    for (int i = 0; i < 10 && d.state() != S::kSwitchOnDisabled; ++i) {
      cw = next_controlword(decode_statusword(d.statusword()), Target::kSwitchOnDisabled, cw);
      d.on_controlword(cw);
      if (k < path.size()) path[k++] = d.state();
    }
    EXPECT_EQ(k, 3u);
    EXPECT_EQ(path[0], S::kSwitchedOn);
    EXPECT_EQ(path[1], S::kReadyToSwitchOn);
    EXPECT_EQ(path[2], S::kSwitchOnDisabled);
  }
}

TEST(Cia402Master, FaultResetIsAnEdge) {
  EXPECT_EQ(next_controlword(S::kFault, Target::kOperationEnabled, 0x0F), 0x80);
  EXPECT_EQ(next_controlword(S::kFault, Target::kOperationEnabled, 0x80), 0x00);
  EXPECT_EQ(next_controlword(S::kFault, Target::kSwitchOnDisabled, 0x00), 0x80);
  DriveStateMachine d = drive_in(S::kFault);
  d.on_controlword(0x80);
  EXPECT_EQ(d.state(), S::kSwitchOnDisabled);
  d = drive_in(S::kFault);
  d.on_controlword(0x80);  // reset edge
  d.on_event(DriveEvent::kFault);
  d.on_event(DriveEvent::kFaultReactionDone);
  d.on_controlword(0x80);  // bit 7 held: no new edge, stays in fault
  EXPECT_EQ(d.state(), S::kFault);
  EXPECT_EQ(next_controlword(S::kUnknown, Target::kOperationEnabled, 0x0F), 0x00);
  EXPECT_EQ(next_controlword(static_cast<S>(99), Target::kOperationEnabled, 0x0F), 0x00);
}

TEST(Cia402Drive, StatuswordCarriesVoltageAndRemote) {
  for (S s : kStates) {
    const DriveStateMachine d = drive_in(s);
    const std::uint16_t sw = d.statusword();
    EXPECT_EQ(decode_statusword(sw), s);
    EXPECT_NE(sw & statusword::kRemote, 0);
  }
  EXPECT_NE(drive_in(S::kOperationEnabled).statusword() & statusword::kVoltageEnabled, 0);
  EXPECT_EQ(drive_in(S::kSwitchOnDisabled).statusword() & statusword::kVoltageEnabled, 0);
}

TEST(Cia402Objects, IndicesAndModes) {
  EXPECT_EQ(object::kControlword, 0x6040);
  EXPECT_EQ(object::kStatusword, 0x6041);
  EXPECT_EQ(object::kModesOfOperation, 0x6060);
  EXPECT_EQ(object::kModesOfOperationDisplay, 0x6061);
  EXPECT_EQ(object::kPositionActual, 0x6064);
  EXPECT_EQ(object::kVelocityActual, 0x606C);
  EXPECT_EQ(object::kTargetTorque, 0x6071);
  EXPECT_EQ(object::kRatedTorque, 0x6076);
  EXPECT_EQ(object::kTorqueActual, 0x6077);
  EXPECT_EQ(static_cast<int>(Mode::kCyclicSyncTorque), 10);
}

TEST(Cia402Objects, TorqueScaling) {
  constexpr std::uint32_t kRated = 176000;  // 176 N m in mN m
  std::int16_t pm = 0;
  ASSERT_EQ(torque_to_per_mille(17.6, kRated, pm), Status::kOk);
  EXPECT_EQ(pm, 100);
  ASSERT_EQ(torque_to_per_mille(-176.0, kRated, pm), Status::kOk);
  EXPECT_EQ(pm, -1000);
  EXPECT_DOUBLE_EQ(per_mille_to_torque(-1000, kRated), -176.0);
  EXPECT_EQ(torque_to_per_mille(1e9, kRated, pm), Status::kClamped);
  EXPECT_EQ(pm, INT16_MAX);
  EXPECT_EQ(torque_to_per_mille(-1e9, kRated, pm), Status::kClamped);
  EXPECT_EQ(pm, INT16_MIN);
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                     -std::numeric_limits<double>::infinity()}) {
    pm = 123;
    EXPECT_EQ(torque_to_per_mille(bad, kRated, pm), Status::kNonFinite);
    EXPECT_EQ(pm, 0);  // no torque
  }
  pm = 5;
  EXPECT_EQ(torque_to_per_mille(1.0, 0, pm), Status::kInvalidArgument);
  EXPECT_EQ(pm, 0);
  EXPECT_EQ(per_mille_to_torque(100, 0), 0.0);
  // round trip within half a per mille over the whole range
  for (int v = -32768; v <= 32767; v += 7) {
    const double t = per_mille_to_torque(static_cast<std::int16_t>(v), kRated);
    ASSERT_EQ(torque_to_per_mille(t, kRated, pm), Status::kOk);
    EXPECT_EQ(pm, v);
  }
}

// 0x2071 / 0x2077 (manufacturer-specific, INTEGER32 in 0.1 mN m): rounding to nearest,
// halves away from zero, saturation only beyond what rounds into INTEGER32.
TEST(Cia402Objects, FineTorqueScaling) {
  const double tie = 12.5 / 1e4;  // 12.5 units
  ASSERT_EQ(tie * 1e4, 12.5);     // the product is the exact tie, or the row below tests nothing
  constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  struct Row {
    double torque_nm;
    std::int32_t expected;
    Status status;
  };
  const Row rows[] = {
      {0.0, 0, Status::kOk},
      {12.3456, 123456, Status::kOk},
      {-176.0, -1760000, Status::kOk},
      {0.00004, 0, Status::kOk},  // 0.4 units
      {0.00006, 1, Status::kOk},  // 0.6 units
      {-0.00006, -1, Status::kOk},
      {tie, 13, Status::kOk},
      {-tie, -13, Status::kOk},
      {214748.3647, INT32_MAX, Status::kOk},  // rounds into INTEGER32: not clamped
      {-214748.3648, INT32_MIN, Status::kOk},
      {214748.36475, INT32_MAX, Status::kClamped},  // 2147483647.5 units
      {-214748.36485, INT32_MIN, Status::kClamped},
      {1e9, INT32_MAX, Status::kClamped},
      {-1e9, INT32_MIN, Status::kClamped},
      {kNan, 0, Status::kNonFinite},
      {kInf, 0, Status::kNonFinite},
      {-kInf, 0, Status::kNonFinite},
  };
  for (const Row& r : rows) {
    std::int32_t out = 77;
    EXPECT_EQ(torque_to_fine(r.torque_nm, out), r.status) << r.torque_nm;
    EXPECT_EQ(out, r.expected) << r.torque_nm;
  }
  EXPECT_EQ(kFineTorqueUnitsPerMnm, 10u);
  EXPECT_DOUBLE_EQ(fine_to_torque(-1760000), -176.0);
  EXPECT_DOUBLE_EQ(fine_to_torque(1), 1e-4);
  // round trip over the whole range
  for (std::int64_t v = INT32_MIN; v <= INT32_MAX; v += 9'999'991) {
    std::int32_t out = 0;
    ASSERT_EQ(torque_to_fine(fine_to_torque(static_cast<std::int32_t>(v)), out), Status::kOk) << v;
    EXPECT_EQ(out, v);
  }
}
