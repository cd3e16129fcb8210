#pragma once
// Emulated CiA 402 joint drive (one per joint, node-IDs 1..7): the hal's drive-side
// state machine behind controlword 0x6040 / statusword 0x6041, cyclic synchronous torque
// (mode 10) only, encoder and torque quantization as configured, faults with EMCY.
// Target torque: 0x6071 (INTEGER16, per mille of 0x6076, CiA 402) or the manufacturer
// object 0x2071 (INTEGER32, 0.1 mN m), whichever an RPDO maps (docs/hal.md).
// Cyclic behaviour at every SYNC in operational: sample position / velocity / torque and
// the statusword, send the TPDOs, then write the RPDO data received since the previous
// SYNC and apply its target torque until the next SYNC. A torque computed from the
// feedback of SYNC k therefore acts from SYNC k+1 (the one-cycle delay of CST drives).
// The automatic transitions of the CiA 402 state machine (fault reaction active -> fault,
// quick stop active -> switch on disabled) progress with time (tick()), in every NMT
// state, without SYNC.
#include <cstdint>
#include <string>

#include "lwrctl/emulated/node.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/cia402/objects.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"

namespace lwrctl::emulated {

// The dictionary is the EDS's (lwrctl_drive.eds unless `eds` names another); the four
// drive data below are this drive's values over the EDS's DefaultValue of their objects.
struct DriveConfig {
  std::string eds{};  // CiA 306 EDS file; empty: firmware/boards/linux/config/lwrctl_drive.eds
  std::uint8_t node{1};
  int joint{0};                              // plant joint index
  std::uint32_t rated_torque_mnm{176'000};   // 0x6076
  std::uint32_t encoder_increments{16384};   // 0x608F sub 1, per motor revolution
  std::uint32_t gear_ratio{160};             // 0x6091 sub 1 : sub 2 (= 1)
  std::uint16_t max_torque_per_mille{1000};  // 0x6072 default
  // Quick stop active lasts this long before transition 12 (0x605A = 1..4). The drive
  // removes its torque at once (a torque drive's quick stop: the brakes hold the arm),
  // so the default ramp is 0: switch on disabled at the next tick().
  std::uint64_t quick_stop_ramp_ns{0};
};

namespace drive_od {
inline constexpr std::uint16_t kSimulateFault = 0x2002;  // UNSIGNED16 wo: EMCY code to raise
// Manufacturer target torque / torque actual, INTEGER32 in 0.1 mN m (the hal's
// constants). The drive applies 0x2071 when an RPDO maps it, else 0x6071; mapping both
// is refused.
inline constexpr std::uint16_t kTargetTorqueFine = hal::cia402::object::kTargetTorqueFine;
inline constexpr std::uint16_t kTorqueActualFine = hal::cia402::object::kTorqueActualFine;
inline constexpr std::uint16_t kAbortConnection = 0x6007;  // INTEGER16
inline constexpr std::uint16_t kErrorCode = 0x603F;        // UNSIGNED16
inline constexpr std::uint16_t kQuickStopOption = 0x605A;  // INTEGER16
inline constexpr std::uint16_t kMaxTorque = 0x6072;        // UNSIGNED16 per mille
inline constexpr std::uint16_t kEncoderResolution = 0x608F;
inline constexpr std::uint16_t kGearRatio = 0x6091;
inline constexpr std::uint16_t kSupportedModes = 0x6502;
inline constexpr std::uint16_t kEmcyOverTemperature = 0x4310;  // CiA 402: excess temperature drive
inline constexpr std::uint16_t kEmcyFollowingError = 0x8611;   // CiA 402: following error
}  // namespace drive_od

class EmulatedDrive final : public Node {
 public:
  EmulatedDrive(can::Port& port, JointPlantIo& plant, const DriveConfig& cfg);

  // Fault injection: the condition stays until clear_fault_condition(); while it is
  // present a fault reset is refused (the drive stays in fault).
  void inject_fault(std::uint16_t emcy_code) noexcept;
  void inject_over_temperature() noexcept { inject_fault(drive_od::kEmcyOverTemperature); }
  void inject_following_error() noexcept { inject_fault(drive_od::kEmcyFollowingError); }
  void clear_fault_condition() noexcept { fault_condition_ = false; }

  [[nodiscard]] hal::cia402::DriveState state() const noexcept { return dsm_.state(); }
  [[nodiscard]] double applied_torque() const noexcept {
    return applied_;
  }  // N m, after quantization
  [[nodiscard]] const DriveConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] double increments_per_rad() const noexcept;
  // Refused controlwords (commands with no transition from the present state).
  [[nodiscard]] std::uint32_t refused_commands() const noexcept { return refused_; }

 private:
  [[nodiscard]] std::uint32_t check_device_write(const Object& o, std::int64_t v) noexcept override;
  [[nodiscard]] std::uint32_t check_mapping(
      bool rpdo, std::uint16_t number, std::span<const cia301::PdoEntry> entries) noexcept override;
  void on_written(Object& o) noexcept override;
  void on_sync_sample(std::uint64_t now_ns) noexcept override;
  void on_sync_apply(std::uint64_t now_ns) noexcept override;
  void on_tick(std::uint64_t now_ns) noexcept override;
  void on_nmt(cia301::NmtState from, cia301::NmtState to) noexcept override;
  void on_reset_application() noexcept override;
  void on_power_off() noexcept override;
  void apply(double torque_nm) noexcept;
  [[nodiscard]] std::int64_t max_torque_fine() const noexcept;  // 0x6072 in 0.1 mN m
  void update_status() noexcept;

  JointPlantIo* plant_;
  DriveConfig cfg_;
  hal::cia402::DriveStateMachine dsm_{};
  bool fault_condition_{false};
  bool internal_limit_{false};
  double applied_{0.0};
  std::uint32_t refused_{0};
  Object* controlword_{nullptr};
  hal::cia402::DriveState ticked_state_{hal::cia402::DriveState::kNotReadyToSwitchOn};
  std::uint64_t entered_ns_{0};  // first tick() in ticked_state_
};

}  // namespace lwrctl::emulated
