#include "lwrctl/emulated/drive.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <numbers>
#include <tuple>

#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"
#include "lwrctl/hal/cia402/objects.hpp"

namespace lwrctl::emulated {

namespace {
namespace c402 = hal::cia402;
namespace obj = hal::cia402::object;
using c402::DriveState;
using cia301::SdoAbort;
constexpr std::uint32_t code(SdoAbort a) noexcept { return static_cast<std::uint32_t>(a); }
constexpr std::int8_t kCst = static_cast<std::int8_t>(c402::Mode::kCyclicSyncTorque);

std::int64_t wrap_i32(double x) noexcept {
  if (!std::isfinite(x)) return 0;
  const double r = std::round(x);
  const double m = 4294967296.0;
  double w = std::fmod(r, m);
  if (w >= 2147483648.0) w -= m;
  if (w < -2147483648.0) w += m;
  return static_cast<std::int64_t>(w);
}

std::uint8_t register_bits(std::uint16_t c) noexcept {
  std::uint8_t r = cia301::error_register::kGeneric;
  switch (cia301::emcy_class(c)) {
    case cia301::EmcyClass::kCurrent:
      r |= cia301::error_register::kCurrent;
      break;
    case cia301::EmcyClass::kVoltage:
      r |= cia301::error_register::kVoltage;
      break;
    case cia301::EmcyClass::kTemperature:
      r |= cia301::error_register::kTemperature;
      break;
    case cia301::EmcyClass::kCommunication:
    case cia301::EmcyClass::kProtocol:
      r |= cia301::error_register::kCommunication;
      break;
    default:
      r |= cia301::error_register::kDeviceProfile;
      break;
  }
  return r;
}

// A command that re-asserts the present state is accepted without a transition.
bool reasserts(DriveState s, c402::Command c) noexcept {
  switch (c) {
    case c402::Command::kNone:
      return true;
    case c402::Command::kShutdown:
      return s == DriveState::kReadyToSwitchOn;
    case c402::Command::kSwitchOn:
      return s == DriveState::kSwitchedOn;
    case c402::Command::kEnableOperation:
      return s == DriveState::kOperationEnabled;
    case c402::Command::kDisableVoltage:
      return s == DriveState::kSwitchOnDisabled;
    case c402::Command::kQuickStop:
      return s == DriveState::kSwitchOnDisabled || s == DriveState::kQuickStopActive;
    case c402::Command::kFaultReset:
      return false;
  }
  return false;
}
}  // namespace

EmulatedDrive::EmulatedDrive(can::Port& port, JointPlantIo& plant, const DriveConfig& cfg)
    : Node(port, cfg.node, load_node_eds(cfg.eds, "lwrctl_drive.eds")), plant_(&plant), cfg_(cfg) {
  using D = DataType;
  // The objects this drive's behaviour (below, docs/hal.md) reads and writes.
  for (const auto& [index, sub, type] :
       std::initializer_list<std::tuple<std::uint16_t, std::uint8_t, D>>{
           {drive_od::kSimulateFault, 0, D::kU16},
           {drive_od::kTargetTorqueFine, 0, D::kI32},
           {drive_od::kTorqueActualFine, 0, D::kI32},
           {drive_od::kAbortConnection, 0, D::kI16},
           {drive_od::kErrorCode, 0, D::kU16},
           {obj::kControlword, 0, D::kU16},
           {obj::kStatusword, 0, D::kU16},
           {drive_od::kQuickStopOption, 0, D::kI16},
           {obj::kModesOfOperation, 0, D::kI8},
           {obj::kModesOfOperationDisplay, 0, D::kI8},
           {obj::kPositionActual, 0, D::kI32},
           {obj::kVelocityActual, 0, D::kI32},
           {obj::kTargetTorque, 0, D::kI16},
           {drive_od::kMaxTorque, 0, D::kU16},
           {obj::kRatedTorque, 0, D::kU32},
           {obj::kTorqueActual, 0, D::kI16},
           {drive_od::kEncoderResolution, 1, D::kU32},
           {drive_od::kGearRatio, 1, D::kU32},
       }) {
    require(index, sub, type);
  }
  // This drive's own parameters (its motor, encoder and gear: the bus file's drive data)
  // over the EDS defaults.
  set_default(drive_od::kMaxTorque, 0, cfg.max_torque_per_mille);
  set_default(obj::kRatedTorque, 0, cfg.rated_torque_mnm);
  set_default(drive_od::kEncoderResolution, 1, cfg.encoder_increments);
  set_default(drive_od::kGearRatio, 1, cfg.gear_ratio);
  controlword_ = find_mut(obj::kControlword, 0);
}

double EmulatedDrive::increments_per_rad() const noexcept {
  return static_cast<double>(cfg_.encoder_increments) * static_cast<double>(cfg_.gear_ratio) /
         (2.0 * std::numbers::pi);
}

std::uint32_t EmulatedDrive::check_device_write(const Object& o, std::int64_t v) noexcept {
  switch (o.def.index) {
    case obj::kModesOfOperation:
      if (v != 0 && v != kCst) return code(SdoAbort::kInvalidValue);  // 0x6502: only cst
      if (state() == DriveState::kOperationEnabled &&
          v != value(obj::kModesOfOperationDisplay, 0)) {
        return code(
            SdoAbort::kCannotTransferDeviceState);  // no mode change while operation enabled
      }
      return 0;
    case obj::kTargetTorque:
    case drive_od::kTargetTorqueFine: {
      const std::int64_t lim =
          o.def.index == obj::kTargetTorque ? value(drive_od::kMaxTorque, 0) : max_torque_fine();
      if (v > lim) return code(SdoAbort::kValueTooHigh);
      if (v < -lim) return code(SdoAbort::kValueTooLow);
      return 0;
    }
    case drive_od::kSimulateFault: {
      const auto c = cia301::emcy_class(static_cast<std::uint16_t>(v));
      if (c == cia301::EmcyClass::kNoError || c == cia301::EmcyClass::kUnknown)
        return code(SdoAbort::kInvalidValue);
      return 0;
    }
    default:
      return 0;
  }
}

// 0x6072 (per mille of 0x6076, mN m) in 0.1 mN m, rounded toward zero so that a 0x2071
// within it never exceeds the per-mille limit; 0x6072 <= 3000 and 0x6076 < 2^32 keep
// the product in int64.
std::int64_t EmulatedDrive::max_torque_fine() const noexcept {
  return value(drive_od::kMaxTorque, 0) * static_cast<std::int64_t>(cfg_.rated_torque_mnm) *
         c402::kFineTorqueUnitsPerMnm / 1000;
}

// At most one target torque object in the RPDOs: the drive applies the mapped one, and
// with both it could not tell which the master means. Refused when the second one's
// mapping is enabled (0x06040043 general parameter incompatibility, CiA 301 Table 22).
std::uint32_t EmulatedDrive::check_mapping(bool rpdo, std::uint16_t number,
                                           std::span<const cia301::PdoEntry> entries) noexcept {
  if (!rpdo) return 0;
  bool per_mille = rpdo_maps(obj::kTargetTorque, 0, number);
  bool fine = rpdo_maps(drive_od::kTargetTorqueFine, 0, number);
  for (const cia301::PdoEntry& e : entries) {
    per_mille = per_mille || (e.index == obj::kTargetTorque && e.sub == 0);
    fine = fine || (e.index == drive_od::kTargetTorqueFine && e.sub == 0);
  }
  return per_mille && fine ? code(SdoAbort::kGeneralParameterIncompatibility) : 0;
}

void EmulatedDrive::update_status() noexcept {
  std::uint16_t sw = dsm_.statusword();
  if (internal_limit_) sw = static_cast<std::uint16_t>(sw | c402::statusword::kInternalLimit);
  set_value(obj::kStatusword, 0, sw);
}

void EmulatedDrive::on_written(Object& o) noexcept {
  if (&o == controlword_) {
    const auto cw = static_cast<std::uint16_t>(o.value);
    const DriveState before = dsm_.state();
    const c402::Command cmd = c402::decode_controlword(cw, 0);  // for the refusal count only
    // Transition 16 (quick stop active -> operation enabled) with option codes 5..8 only.
    dsm_.set_quick_stop_to_enabled(value(drive_od::kQuickStopOption, 0) >= 5);
    if (before == DriveState::kFault && fault_condition_) {
      // The cause is still present: a fault reset cannot clear it.
    } else {
      dsm_.on_controlword(cw);
    }
    const DriveState after = dsm_.state();
    if (after == before && !reasserts(before, cmd)) ++refused_;
    if (before == DriveState::kFault && after != DriveState::kFault) {
      set_value(drive_od::kErrorCode, 0, 0);
      set_value(od::kErrorRegister, 0, 0);
      send_emcy(0x0000, 0);  // error reset (CiA 301 §7.2.7.1)
    }
    if (after != DriveState::kOperationEnabled && after != before) apply(0.0);
    update_status();
    return;
  }
  if (o.def.index == obj::kModesOfOperation) {
    set_value(obj::kModesOfOperationDisplay, 0, o.value);
    return;
  }
  if (o.def.index == drive_od::kSimulateFault) inject_fault(static_cast<std::uint16_t>(o.value));
}

void EmulatedDrive::inject_fault(std::uint16_t emcy_code) noexcept {
  if (!powered()) return;
  fault_condition_ = true;
  const std::uint8_t reg = register_bits(emcy_code);
  set_value(drive_od::kErrorCode, 0, emcy_code);
  set_value(od::kErrorRegister, 0, value(od::kErrorRegister, 0) | reg);
  dsm_.on_event(c402::DriveEvent::kFault);  // transition 13: fault reaction active
  apply(0.0);                               // fault reaction of a torque drive: power stage off
  update_status();
  send_emcy(emcy_code, static_cast<std::uint8_t>(value(od::kErrorRegister, 0)));
}

void EmulatedDrive::on_sync_sample(std::uint64_t) noexcept {
  const double k = increments_per_rad();
  set_value(obj::kPositionActual, 0, wrap_i32(plant_->position(cfg_.joint) * k));
  set_value(obj::kVelocityActual, 0, wrap_i32(plant_->velocity(cfg_.joint) * k));
  const double tau = plant_->torque(cfg_.joint);
  // Both torque actual objects, saturated to their data type (0 if not finite).
  std::int16_t pm = 0;
  (void)c402::torque_to_per_mille(tau, cfg_.rated_torque_mnm, pm);
  set_value(obj::kTorqueActual, 0, pm);
  std::int32_t fine = 0;
  (void)c402::torque_to_fine(tau, fine);
  set_value(drive_od::kTorqueActualFine, 0, fine);
  update_status();
}

// CiA 402-2 §6.3: transitions 14 (fault reaction active -> fault) and 12 (quick stop
// active -> switch on disabled, quick stop option codes 1..4; 0 as well, this drive has
// no other way to disable) are the drive's own, after its reaction; they need neither a
// SYNC nor NMT operational. The fault reaction (power stage off) is done when
// inject_fault() returns, so fault follows at the next tick; quick stop active lasts
// DriveConfig::quick_stop_ramp_ns from its first tick.
void EmulatedDrive::on_tick(std::uint64_t now_ns) noexcept {
  if (dsm_.state() != ticked_state_) {
    ticked_state_ = dsm_.state();
    entered_ns_ = now_ns;
  }
  const std::int64_t qs = value(drive_od::kQuickStopOption, 0);
  if (ticked_state_ == DriveState::kFaultReactionActive) {
    dsm_.on_event(c402::DriveEvent::kFaultReactionDone);
  } else if (ticked_state_ == DriveState::kQuickStopActive && qs <= 4 &&
             now_ns - entered_ns_ >= cfg_.quick_stop_ramp_ns) {
    dsm_.on_event(c402::DriveEvent::kQuickStopDone);
  } else {
    return;
  }
  ticked_state_ = dsm_.state();
  entered_ns_ = now_ns;
  update_status();
}

void EmulatedDrive::on_sync_apply(std::uint64_t) noexcept {
  internal_limit_ = false;
  double tau = 0.0;
  if (dsm_.state() == DriveState::kOperationEnabled &&
      value(obj::kModesOfOperationDisplay, 0) == kCst) {
    // The target an RPDO maps (check_mapping allows one); 0x6071 without any.
    if (!rpdo_maps(drive_od::kTargetTorqueFine, 0)) {
      const std::int64_t lim_pm = value(drive_od::kMaxTorque, 0);
      const std::int64_t pm = value(obj::kTargetTorque, 0);
      const std::int64_t c = std::clamp(pm, -lim_pm, lim_pm);
      internal_limit_ = c != pm;
      const double rated = static_cast<double>(cfg_.rated_torque_mnm);
      tau = static_cast<double>(c) * rated / 1e6;  // per mille of mN m -> N m
    } else {
      const std::int64_t lim = max_torque_fine();
      const std::int64_t f = value(drive_od::kTargetTorqueFine, 0);
      const std::int64_t c = std::clamp(f, -lim, lim);
      internal_limit_ = c != f;
      tau = c402::fine_to_torque(static_cast<std::int32_t>(c));  // |c| <= |f|: an INTEGER32
    }
  }
  apply(tau);
  update_status();
}

void EmulatedDrive::apply(double torque_nm) noexcept {
  applied_ = torque_nm;
  plant_->set_torque(cfg_.joint, torque_nm);
}

void EmulatedDrive::on_nmt(cia301::NmtState from, cia301::NmtState to) noexcept {
  if (from != cia301::NmtState::kOperational || to == cia301::NmtState::kOperational) return;
  // Leaving operational: no more SYNC / RPDO. Abort connection option code (0x6007).
  if (dsm_.state() == DriveState::kOperationEnabled ||
      dsm_.state() == DriveState::kQuickStopActive) {
    switch (value(drive_od::kAbortConnection, 0)) {
      case 1:
        inject_fault(0x8100);
        fault_condition_ = false;
        break;  // fault signal (communication)
      case 2:
        dsm_.on_controlword(c402::controlword::kCmdDisableVoltage);
        break;
      case 3:
        dsm_.on_controlword(c402::controlword::kCmdQuickStop);
        break;  // on_tick: 12
      default:
        break;
    }
  }
  apply(0.0);  // outside operational the drive applies no torque
  update_status();
}

void EmulatedDrive::on_reset_application() noexcept {
  dsm_ = {};
  dsm_.on_event(c402::DriveEvent::kSelfTestDone);  // transition 1: self test passes at once
  fault_condition_ = false;
  internal_limit_ = false;
  ticked_state_ = dsm_.state();
  entered_ns_ = 0;
  apply(0.0);
  update_status();
}

void EmulatedDrive::on_power_off() noexcept { apply(0.0); }

}  // namespace lwrctl::emulated
