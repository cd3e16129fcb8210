#pragma once
// CiA 402-2 §6.3 (device control): the drive state machine (power drive system,
// Figure "state machine"), the statusword state coding (0x6041, Table "state coding")
// and the controlword commands (0x6040, Table "command coding").
//
// Statusword bits: 0 ready to switch on, 1 switched on, 2 operation enabled, 3 fault,
// 4 voltage enabled, 5 quick stop (active LOW: 0 = quick stop active), 6 switch on
// disabled, 7 warning, 9 remote, 10 target reached, 11 internal limit active.
// Controlword bits: 0 switch on, 1 enable voltage, 2 quick stop (active LOW),
// 3 enable operation, 7 fault reset (0 -> 1 edge), 8 halt.
#include <array>
#include <cstddef>
#include <cstdint>

namespace lwrctl::hal::cia402 {

enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  // statusword matching no row: treat as not operational
};
inline constexpr std::size_t kDriveStateCount = 9;
[[nodiscard]] const char* to_string(DriveState s) noexcept;

namespace statusword {
inline constexpr std::uint16_t kReadyToSwitchOn = 0x0001;
inline constexpr std::uint16_t kSwitchedOn = 0x0002;
inline constexpr std::uint16_t kOperationEnabled = 0x0004;
inline constexpr std::uint16_t kFault = 0x0008;
inline constexpr std::uint16_t kVoltageEnabled = 0x0010;
inline constexpr std::uint16_t kQuickStop = 0x0020;  // 0 = quick stop active
inline constexpr std::uint16_t kSwitchOnDisabled = 0x0040;
inline constexpr std::uint16_t kWarning = 0x0080;
inline constexpr std::uint16_t kRemote = 0x0200;
inline constexpr std::uint16_t kTargetReached = 0x0400;
inline constexpr std::uint16_t kInternalLimit = 0x0800;
// State coding masks: bits 0-3 and 6, plus bit 5 where it distinguishes states.
inline constexpr std::uint16_t kMaskShort = 0x004F;
inline constexpr std::uint16_t kMaskLong = 0x006F;
}  // namespace statusword

struct StateCoding {
  std::uint16_t mask;
  std::uint16_t value;
  DriveState state;
};
// The state coding table of CiA 402-2 (8 rows; no statusword matches two rows).
inline constexpr std::size_t kStateCodingRows = 8;
[[nodiscard]] const StateCoding* state_coding_table() noexcept;
// Classifies a statusword: the row it matches, or kUnknown.
[[nodiscard]] DriveState decode_statusword(std::uint16_t sw) noexcept;
// The canonical statusword of a state (state bits only; kUnknown -> 0, which decodes as
// not ready to switch on).
[[nodiscard]] std::uint16_t encode_state(DriveState s) noexcept;

namespace controlword {
inline constexpr std::uint16_t kSwitchOn = 0x0001;
inline constexpr std::uint16_t kEnableVoltage = 0x0002;
inline constexpr std::uint16_t kQuickStop = 0x0004;  // 0 = quick stop
inline constexpr std::uint16_t kEnableOperation = 0x0008;
inline constexpr std::uint16_t kFaultReset = 0x0080;
inline constexpr std::uint16_t kHalt = 0x0100;
// Command values (bits 0-3 and 7; the other bits 0).
inline constexpr std::uint16_t kCmdShutdown = 0x0006;
inline constexpr std::uint16_t kCmdSwitchOn = 0x0007;
inline constexpr std::uint16_t kCmdDisableOperation = 0x0007;
inline constexpr std::uint16_t kCmdEnableOperation = 0x000F;  // also "switch on + enable operation"
inline constexpr std::uint16_t kCmdDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCmdQuickStop = 0x0002;
inline constexpr std::uint16_t kCmdFaultReset = 0x0080;       // as the 0 -> 1 edge of bit 7
}  // namespace controlword

// Commands as a drive decodes them (CiA 402-2 command coding table).
enum class Command : std::uint8_t {
  kNone,              // bit 7 held high without an edge: no command, the drive keeps its state
  kShutdown,          // 0xxx x110
  kSwitchOn,          // 0xxx 0111 (= disable operation when operation enabled)
  kEnableOperation,   // 0xxx 1111 (= switch on + enable operation in ready to switch on)
  kDisableVoltage,    // 0xxx xx0x
  kQuickStop,         // 0xxx x01x
  kFaultReset,        // 0 -> 1 edge of bit 7
};
inline constexpr std::size_t kCommandCount = 7;
[[nodiscard]] const char* to_string(Command c) noexcept;

// Decodes a controlword given the previous one (for the fault reset edge).
[[nodiscard]] Command decode_controlword(std::uint16_t cw, std::uint16_t previous_cw) noexcept;

// Master side: the controlword that moves a drive in `current` one step towards the
// target, given the controlword sent last cycle (fault reset needs bit 7 low first, then
// the rising edge). Call once per cycle with the statusword just read.
//  - towards kOperationEnabled: 0x06 -> 0x07 -> 0x0F; from fault: 0x00 then 0x80 edge;
//    from quick stop active: disable voltage (0x00), then up again from switch on
//    disabled (transition 16, quick stop -> operation enabled, is optional in a drive).
//  - towards kSwitchOnDisabled: operation enabled -> disable operation 0x07 (transition 5
//    runs the disable operation option code, 0x605C, i.e. a controlled stop, instead of
//    transition 9's immediate power removal), switched on -> 0x06, ready -> 0x00; a
//    fault is reset to switch on disabled.
enum class Target : std::uint8_t { kOperationEnabled, kSwitchOnDisabled };
// Inline with its tables: every joint's controlword is formed in every cycle.
namespace detail {
// Master: next controlword per state, towards operation enabled / switch on disabled.
// 0xFFFF marks "fault reset edge" (computed from the previous controlword).
inline constexpr std::uint16_t kEdge = 0xFFFF;
inline constexpr std::array<std::uint16_t, kDriveStateCount> kTowardsEnabled = {
    controlword::kCmdDisableVoltage,   // not ready: wait for the drive's self test
    controlword::kCmdShutdown,         // switch on disabled -> 2
    controlword::kCmdSwitchOn,         // ready to switch on -> 3
    controlword::kCmdEnableOperation,  // switched on -> 4
    controlword::kCmdEnableOperation,  // operation enabled: hold
    controlword::kCmdDisableVoltage,   // quick stop active -> 12, then up again
    controlword::kCmdDisableVoltage,   // fault reaction active: wait
    kEdge,                             // fault -> 15
    controlword::kCmdDisableVoltage,   // unknown: the safe command
};
inline constexpr std::array<std::uint16_t, kDriveStateCount> kTowardsDisabled = {
    controlword::kCmdDisableVoltage,    // not ready
    controlword::kCmdDisableVoltage,    // switch on disabled: hold
    controlword::kCmdDisableVoltage,    // ready to switch on -> 7
    controlword::kCmdShutdown,          // switched on -> 6
    controlword::kCmdDisableOperation,  // operation enabled -> 5 (controlled stop)
    controlword::kCmdDisableVoltage,    // quick stop active -> 12
    controlword::kCmdDisableVoltage,    // fault reaction active: wait
    kEdge,                              // fault -> 15
    controlword::kCmdDisableVoltage,    // unknown
};
}  // namespace detail
[[nodiscard]] inline std::uint16_t next_controlword(DriveState current, Target target,
                                                    std::uint16_t previous_cw) noexcept {
  const auto c = static_cast<std::size_t>(current);
  const std::size_t i = c < kDriveStateCount ? c : static_cast<std::size_t>(DriveState::kUnknown);
  const std::uint16_t cw = target == Target::kOperationEnabled ? detail::kTowardsEnabled[i]
                                                               : detail::kTowardsDisabled[i];
  if (cw != detail::kEdge) return cw;
  // Fault reset acts on the rising edge of bit 7: bit 7 low first, then high.
  return (previous_cw & controlword::kFaultReset) != 0 ? controlword::kCmdDisableVoltage
                                                       : controlword::kCmdFaultReset;
}

// ------------------------------------------------------------------ drive side
// Internal events of the drive (not controlword commands).
enum class DriveEvent : std::uint8_t {
  kSelfTestDone,         // transition 1: not ready to switch on -> switch on disabled
  kFault,                // transition 13: any state -> fault reaction active
  kFaultReactionDone,    // transition 14: fault reaction active -> fault
  kQuickStopDone,        // transition 12 (quick stop option codes 1..4): -> switch on disabled
};

// The drive's reaction to a command (CiA 402-2 transitions 2-12, 15, 16). States where
// the command has no transition keep their state. `quick_stop_to_enabled` allows
// transition 16 (quick stop option codes 5..8: stay in quick stop active and accept
// enable operation).
[[nodiscard]] DriveState drive_on_command(DriveState s, Command c, bool quick_stop_to_enabled = false) noexcept;
[[nodiscard]] DriveState drive_on_event(DriveState s, DriveEvent e) noexcept;

// An emulated drive's device control: feed the controlword of each cycle and the
// internal events; read its statusword.
class DriveStateMachine {
 public:
  void on_controlword(std::uint16_t cw) noexcept;
  void on_event(DriveEvent e) noexcept { state_ = drive_on_event(state_, e); }
  [[nodiscard]] DriveState state() const noexcept { return state_; }
  // State bits, voltage enabled (bit 4) while the power stage is on (switched on,
  // operation enabled, quick stop active, fault reaction active), remote (bit 9).
  [[nodiscard]] std::uint16_t statusword() const noexcept;
  void set_quick_stop_to_enabled(bool v) noexcept { quick_stop_to_enabled_ = v; }

 private:
  DriveState state_{DriveState::kNotReadyToSwitchOn};
  std::uint16_t last_cw_{0};
  bool quick_stop_to_enabled_{false};
};

}  // namespace lwrctl::hal::cia402
