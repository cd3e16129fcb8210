#include "lwrctl/hal/cia402/state_machine.hpp"

#include <array>

namespace lwrctl::hal::cia402 {

namespace {
using S = DriveState;
using C = Command;

// CiA 402-2 §6.3.2 statusword state coding (x = don't care):
//   not ready to switch on  xxxx xxxx x0xx 0000   mask 0x4F value 0x00
//   switch on disabled      xxxx xxxx x1xx 0000   mask 0x4F value 0x40
//   ready to switch on      xxxx xxxx x01x 0001   mask 0x6F value 0x21
//   switched on             xxxx xxxx x01x 0011   mask 0x6F value 0x23
//   operation enabled       xxxx xxxx x01x 0111   mask 0x6F value 0x27
//   quick stop active       xxxx xxxx x00x 0111   mask 0x6F value 0x07
//   fault reaction active   xxxx xxxx x0xx 1111   mask 0x4F value 0x0F
//   fault                   xxxx xxxx x0xx 1000   mask 0x4F value 0x08
constexpr std::array<StateCoding, kStateCodingRows> kStateCoding = {{
    {statusword::kMaskShort, 0x0000, S::kNotReadyToSwitchOn},
    {statusword::kMaskShort, 0x0040, S::kSwitchOnDisabled},
    {statusword::kMaskLong, 0x0021, S::kReadyToSwitchOn},
    {statusword::kMaskLong, 0x0023, S::kSwitchedOn},
    {statusword::kMaskLong, 0x0027, S::kOperationEnabled},
    {statusword::kMaskLong, 0x0007, S::kQuickStopActive},
    {statusword::kMaskShort, 0x000F, S::kFaultReactionActive},
    {statusword::kMaskShort, 0x0008, S::kFault},
}};

struct CommandCoding {
  std::uint16_t mask;
  std::uint16_t value;
  Command command;
};
// CiA 402-2 §6.3.1 controlword command coding (bit 7 = 0 in all of them); the rows are
// disjoint and together cover every controlword with bit 7 = 0.
constexpr std::array<CommandCoding, 5> kCommandCoding = {{
    {0x0082, 0x0000, C::kDisableVoltage},   // 0xxx xx0x
    {0x0086, 0x0002, C::kQuickStop},        // 0xxx x01x
    {0x0087, 0x0006, C::kShutdown},         // 0xxx x110
    {0x008F, 0x0007, C::kSwitchOn},         // 0xxx 0111
    {0x008F, 0x000F, C::kEnableOperation},  // 0xxx 1111
}};

constexpr std::size_t idx(S s) noexcept { return static_cast<std::size_t>(s); }
constexpr std::size_t idx(C c) noexcept { return static_cast<std::size_t>(c); }

// Drive reaction: kNext[state][command]; the transition numbers of CiA 402-2 Figure
// "state machine" in the comments. Columns: None, Shutdown, SwitchOn, EnableOperation,
// DisableVoltage, QuickStop, FaultReset.
constexpr std::array<std::array<S, kCommandCount>, kDriveStateCount> kNext = {{
    // not ready to switch on: only the drive itself leaves it (transition 1)
    {S::kNotReadyToSwitchOn, S::kNotReadyToSwitchOn, S::kNotReadyToSwitchOn, S::kNotReadyToSwitchOn,
     S::kNotReadyToSwitchOn, S::kNotReadyToSwitchOn, S::kNotReadyToSwitchOn},
    // switch on disabled: shutdown -> 2
    {S::kSwitchOnDisabled, S::kReadyToSwitchOn, S::kSwitchOnDisabled, S::kSwitchOnDisabled, S::kSwitchOnDisabled,
     S::kSwitchOnDisabled, S::kSwitchOnDisabled},
    // ready to switch on: switch on -> 3, switch on + enable operation -> 3 + 4,
    // disable voltage / quick stop -> 7
    {S::kReadyToSwitchOn, S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kSwitchOnDisabled,
     S::kSwitchOnDisabled, S::kReadyToSwitchOn},
    // switched on: shutdown -> 6, enable operation -> 4, disable voltage / quick stop -> 10
    {S::kSwitchedOn, S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kSwitchOnDisabled,
     S::kSwitchOnDisabled, S::kSwitchedOn},
    // operation enabled: shutdown -> 8, disable operation -> 5, disable voltage -> 9,
    // quick stop -> 11
    {S::kOperationEnabled, S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kSwitchOnDisabled,
     S::kQuickStopActive, S::kOperationEnabled},
    // quick stop active: disable voltage -> 12; enable operation -> 16 only if allowed
    // (handled in drive_on_command)
    {S::kQuickStopActive, S::kQuickStopActive, S::kQuickStopActive, S::kQuickStopActive, S::kSwitchOnDisabled,
     S::kQuickStopActive, S::kQuickStopActive},
    // fault reaction active: commands are ignored until the reaction is done (14)
    {S::kFaultReactionActive, S::kFaultReactionActive, S::kFaultReactionActive, S::kFaultReactionActive,
     S::kFaultReactionActive, S::kFaultReactionActive, S::kFaultReactionActive},
    // fault: fault reset -> 15
    {S::kFault, S::kFault, S::kFault, S::kFault, S::kFault, S::kFault, S::kSwitchOnDisabled},
    // unknown (never a drive's own state): stays
    {S::kUnknown, S::kUnknown, S::kUnknown, S::kUnknown, S::kUnknown, S::kUnknown, S::kUnknown},
}};

}  // namespace

const char* to_string(DriveState s) noexcept {
  switch (s) {
    case S::kNotReadyToSwitchOn: return "not ready to switch on";
    case S::kSwitchOnDisabled: return "switch on disabled";
    case S::kReadyToSwitchOn: return "ready to switch on";
    case S::kSwitchedOn: return "switched on";
    case S::kOperationEnabled: return "operation enabled";
    case S::kQuickStopActive: return "quick stop active";
    case S::kFaultReactionActive: return "fault reaction active";
    case S::kFault: return "fault";
    case S::kUnknown: return "unknown";
  }
  return "unknown";
}

const char* to_string(Command c) noexcept {
  switch (c) {
    case C::kNone: return "none";
    case C::kShutdown: return "shutdown";
    case C::kSwitchOn: return "switch on / disable operation";
    case C::kEnableOperation: return "enable operation";
    case C::kDisableVoltage: return "disable voltage";
    case C::kQuickStop: return "quick stop";
    case C::kFaultReset: return "fault reset";
  }
  return "unknown";
}

const StateCoding* state_coding_table() noexcept { return kStateCoding.data(); }

DriveState decode_statusword(std::uint16_t sw) noexcept {
  for (const StateCoding& row : kStateCoding) {
    if ((sw & row.mask) == row.value) return row.state;
  }
  return S::kUnknown;
}

std::uint16_t encode_state(DriveState s) noexcept {
  for (const StateCoding& row : kStateCoding) {
    if (row.state == s) return row.value;
  }
  return 0;
}

Command decode_controlword(std::uint16_t cw, std::uint16_t previous_cw) noexcept {
  if ((cw & controlword::kFaultReset) != 0) {
    return (previous_cw & controlword::kFaultReset) == 0 ? C::kFaultReset : C::kNone;
  }
  for (const CommandCoding& row : kCommandCoding) {
    if ((cw & row.mask) == row.value) return row.command;
  }
  return C::kNone;  // unreachable: the rows cover every controlword with bit 7 = 0
}

DriveState drive_on_command(DriveState s, Command c, bool quick_stop_to_enabled) noexcept {
  if (idx(s) >= kDriveStateCount || idx(c) >= kCommandCount) return S::kUnknown;
  if (s == S::kQuickStopActive && c == C::kEnableOperation && quick_stop_to_enabled) return S::kOperationEnabled;  // 16
  return kNext[idx(s)][idx(c)];
}

DriveState drive_on_event(DriveState s, DriveEvent e) noexcept {
  switch (e) {
    case DriveEvent::kSelfTestDone: return s == S::kNotReadyToSwitchOn ? S::kSwitchOnDisabled : s;
    case DriveEvent::kFault: return (s == S::kFault || s == S::kFaultReactionActive) ? s : S::kFaultReactionActive;
    case DriveEvent::kFaultReactionDone: return s == S::kFaultReactionActive ? S::kFault : s;
    case DriveEvent::kQuickStopDone: return s == S::kQuickStopActive ? S::kSwitchOnDisabled : s;
  }
  return s;
}

void DriveStateMachine::on_controlword(std::uint16_t cw) noexcept {
  state_ = drive_on_command(state_, decode_controlword(cw, last_cw_), quick_stop_to_enabled_);
  last_cw_ = cw;
}

std::uint16_t DriveStateMachine::statusword() const noexcept {
  std::uint16_t sw = encode_state(state_);
  switch (state_) {
    case S::kReadyToSwitchOn:
    case S::kSwitchedOn:
    case S::kOperationEnabled:
    case S::kQuickStopActive:
    case S::kFaultReactionActive: sw = static_cast<std::uint16_t>(sw | statusword::kVoltageEnabled); break;
    default: break;
  }
  return static_cast<std::uint16_t>(sw | statusword::kRemote);
}

}  // namespace lwrctl::hal::cia402
