#include "lwrctl/hal/joint_drives.hpp"

#include <cmath>

#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia402/objects.hpp"

namespace lwrctl::hal {

namespace {
using cia301::PdoEntry;
namespace obj = cia402::object;

constexpr std::uint16_t kProducerHeartbeatTime = 0x1017;  // CiA 301 §7.5.2.31, UNSIGNED16 ms
constexpr std::uint8_t kTransmissionEverySync = 1;        // CiA 301 §7.5.2.35 Table 71
constexpr std::uint8_t kSyncCounterOff = 0;               // no SYNC counter (0x1019 = 0)

bool positive_finite(double v) noexcept { return std::isfinite(v) && v != 0.0; }
}  // namespace

Status JointDrives::init(can::Port& port, const JointDrivesConfig& cfg) noexcept {
  state_ = DrivesState::kUnconfigured;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (!cia301::is_valid_node_id(cfg.node[j]) || cfg.rated_torque_mnm[j] == 0 ||
        !positive_finite(cfg.increments_per_rad[j]) || !positive_finite(cfg.velocity_units_per_rad_s[j])) {
      return Status::kInvalidArgument;
    }
    for (std::size_t k = 0; k < j; ++k) {
      if (cfg.node[k] == cfg.node[j]) return Status::kInvalidArgument;
    }
  }
  if (cfg.cycle_ns == 0 || cfg.heartbeat_timeout_ns == 0) return Status::kInvalidArgument;
  if (cfg.torque_object != TorqueObject::kTargetTorquePerMille &&
      cfg.torque_object != TorqueObject::kTargetTorqueFine) {
    return Status::kInvalidArgument;
  }
  port_ = &port;
  cfg_ = cfg;
  torque_fine_ = cfg.torque_object == TorqueObject::kTargetTorqueFine;
  rpdo1_ = {};
  rpdo1_.entries[0] = PdoEntry{obj::kControlword, 0, obj::kBits16};
  tpdo1_ = {};
  tpdo1_.entries[0] = PdoEntry{obj::kStatusword, 0, obj::kBits16};
  tpdo1_.entries[1] = PdoEntry{obj::kPositionActual, 0, obj::kBits32};
  tpdo2_ = {};
  tpdo2_.entries[0] = PdoEntry{obj::kVelocityActual, 0, obj::kBits32};
  if (torque_fine_) {
    // 16 + 32 + 32 bits of statusword, position and torque actual exceed a classic PDO's
    // 64: torque actual moves next to the velocity.
    rpdo1_.entries[1] = PdoEntry{obj::kTargetTorqueFine, 0, obj::kBits32};
    tpdo2_.entries[1] = PdoEntry{obj::kTorqueActualFine, 0, obj::kBits32};
    tpdo1_.count = 2;
    tpdo2_.count = 2;
  } else {
    rpdo1_.entries[1] = PdoEntry{obj::kTargetTorque, 0, obj::kBits16};
    tpdo1_.entries[2] = PdoEntry{obj::kTorqueActual, 0, obj::kBits16};
    tpdo1_.count = 3;
    tpdo2_.count = 1;
  }
  rpdo1_.count = 2;
  heartbeat_ = {};
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (heartbeat_.configure(cfg.node[j], cfg.heartbeat_timeout_ns) != Status::kOk) return Status::kInvalidArgument;
  }
  statusword_ = {};
  controlword_ = {};
  error_ = DrivesError::kNone;
  configured_ = false;
  state_ = DrivesState::kInitialized;
  return Status::kOk;
}

void JointDrives::fail(DrivesError e, std::size_t joint) noexcept {
  state_ = DrivesState::kError;
  error_ = e;
  error_joint_ = joint;
}

Status JointDrives::send(const can::Frame& f) noexcept {
  const Status s = port_->send(f);
  if (s != Status::kOk) fail(DrivesError::kPortError, 0);
  return s;
}

Status JointDrives::build_steps() noexcept {
  step_count_ = 0;
  step_ = 0;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const std::uint8_t node = cfg_.node[j];
    const auto joint = static_cast<std::uint8_t>(j);
    steps_[step_count_++] = Step{joint, {obj::kModesOfOperation, 0,
                                         static_cast<std::uint32_t>(cia402::Mode::kCyclicSyncTorque), 1}};
    const cia301::PdoConfig pdos[] = {
        {cia301::PdoDirection::kRpdo, 1, cia301::cob::kRpdo1Base + node, kTransmissionEverySync, rpdo1_},
        {cia301::PdoDirection::kTpdo, 1, cia301::cob::kTpdo1Base + node, kTransmissionEverySync, tpdo1_},
        {cia301::PdoDirection::kTpdo, 2, cia301::cob::kTpdo1Base + cia301::cob::kPdoStep + node,
         kTransmissionEverySync, tpdo2_},
    };
    for (const cia301::PdoConfig& p : pdos) {
      std::array<cia301::SdoWrite, cia301::kMaxPdoConfigSteps> w{};
      std::size_t n = 0;
      if (cia301::pdo_config_steps(p, w, n) != Status::kOk) return Status::kInvalidArgument;
      for (std::size_t i = 0; i < n; ++i) steps_[step_count_++] = Step{joint, w[i]};
    }
    steps_[step_count_++] = Step{joint, {kProducerHeartbeatTime, 0, cfg_.heartbeat_producer_ms, 2}};
  }
  return Status::kOk;
}

Status JointDrives::configure(std::uint64_t now_ns) noexcept {
  if (state_ != DrivesState::kInitialized && state_ != DrivesState::kInactive && state_ != DrivesState::kError) {
    return Status::kBadCommand;
  }
  if (build_steps() != Status::kOk) return Status::kInvalidArgument;
  sdo_ = {};
  error_ = DrivesError::kNone;
  abort_code_ = 0;
  state_ = DrivesState::kConfiguring;
  // PDO mapping may only change in pre-operational (CiA 301 §7.3.2.2 Table 76).
  for (std::size_t j = 0; j < kJointCount; ++j) {
    can::Frame f{};
    if (cia301::encode_nmt(cia301::NmtCommand::kEnterPreOperational, cfg_.node[j], f) != Status::kOk) {
      return Status::kInvalidArgument;
    }
    if (const Status s = send(f); s != Status::kOk) return s;
  }
  return advance_configuration(now_ns);
}

Status JointDrives::advance_configuration(std::uint64_t now_ns) noexcept {
  if (sdo_.busy()) return Status::kOk;
  if (step_ == step_count_) {
    for (std::size_t j = 0; j < kJointCount; ++j) {
      can::Frame f{};
      if (cia301::encode_nmt(cia301::NmtCommand::kStart, cfg_.node[j], f) != Status::kOk) return Status::kInvalidArgument;
      if (const Status s = send(f); s != Status::kOk) return s;
      controlword_[j] = cia402::controlword::kCmdDisableVoltage;
    }
    if (sync_.configure(cfg_.cycle_ns, kSyncCounterOff, now_ns) != Status::kOk) return Status::kInvalidArgument;
    configured_ = true;
    state_ = DrivesState::kInactive;
    return Status::kOk;
  }
  const Step& st = steps_[step_];
  can::Frame req{};
  const Status s = sdo_.start_download(cfg_.node[st.joint], st.write.index, st.write.sub, st.write.value, st.write.size,
                                       now_ns, cfg_.sdo_timeout_ns, req);
  if (s != Status::kOk) return s;
  return send(req);
}

Status JointDrives::activate(std::uint64_t now_ns) noexcept {
  if (state_ != DrivesState::kInactive) return Status::kBadCommand;
  state_ = DrivesState::kActivating;
  phase_deadline_ns_ = now_ns + cfg_.activate_timeout_ns;
  return Status::kOk;
}

Status JointDrives::deactivate(std::uint64_t now_ns) noexcept {
  if (!configured_ || (state_ != DrivesState::kActive && state_ != DrivesState::kActivating &&
                       state_ != DrivesState::kError)) {
    return Status::kBadCommand;
  }
  state_ = DrivesState::kDeactivating;
  phase_deadline_ns_ = now_ns + cfg_.activate_timeout_ns;
  return Status::kOk;
}

void JointDrives::handle(const can::Frame& f, std::uint64_t now_ns, JointFeedback& out) noexcept {
  if (heartbeat_.on_frame(f, now_ns) == Status::kOk) return;
  if (emcy_.on_frame(f) == Status::kOk) return;
  if (state_ == DrivesState::kConfiguring) {
    can::Frame abort{};
    switch (sdo_.on_frame(f, abort)) {
      case cia301::SdoRx::kIgnored: break;
      case cia301::SdoRx::kCompleted: ++step_; return;
      case cia301::SdoRx::kServerAborted:
        abort_code_ = sdo_.abort_code();
        fail(DrivesError::kSdoAbort, steps_[step_].joint);
        return;
      case cia301::SdoRx::kProtocolError:
        abort_code_ = sdo_.abort_code();
        (void)port_->send(abort);
        fail(DrivesError::kSdoProtocol, steps_[step_].joint);
        return;
    }
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const std::uint8_t node = cfg_.node[j];
    std::array<std::uint64_t, 3> v{};
    if (cia301::decode_pdo(tpdo1_, cia301::cob::kTpdo1Base + node, f, v) == Status::kOk) {
      statusword_[j] = static_cast<std::uint16_t>(v[0]);
      out.drive[j] = cia402::decode_statusword(statusword_[j]);
      out.q[j] = static_cast<double>(cia301::sign_extend(v[1], 32)) / cfg_.increments_per_rad[j];
      if (!torque_fine_) {
        out.tau[j] = cia402::per_mille_to_torque(
            static_cast<std::int16_t>(cia301::sign_extend(v[2], 16)), cfg_.rated_torque_mnm[j]);
      }
      out.fresh = static_cast<std::uint8_t>(out.fresh | (1u << j));
      return;
    }
    if (cia301::decode_pdo(tpdo2_, cia301::cob::kTpdo1Base + cia301::cob::kPdoStep + node, f, v) == Status::kOk) {
      out.qd[j] = static_cast<double>(cia301::sign_extend(v[0], 32)) / cfg_.velocity_units_per_rad_s[j];
      if (torque_fine_) {
        out.tau[j] =
            cia402::fine_to_torque(static_cast<std::int32_t>(cia301::sign_extend(v[1], 32)));
      }
      return;
    }
  }
}

Status JointDrives::read(std::uint64_t now_ns, JointFeedback& out) noexcept {
  if (port_ == nullptr) return Status::kBadCommand;
  out.fresh = 0;
  for (;;) {
    const std::size_t n = port_->poll(rx_);
    for (std::size_t i = 0; i < n; ++i) handle(rx_[i], now_ns, out);
    if (n < rx_.size()) break;
  }
  for (std::size_t j = 0; j < kJointCount; ++j) out.drive[j] = cia402::decode_statusword(statusword_[j]);
  (void)heartbeat_.check(now_ns);
  // A node silent for longer than its timeout is lost once the drives are running
  // (during configuration the SDO timeout covers a silent drive). Scanning the status
  // rather than check()'s count also catches a timeout that happened while configuring.
  const bool running = state_ == DrivesState::kInactive || state_ == DrivesState::kActivating ||
                       state_ == DrivesState::kActive || state_ == DrivesState::kDeactivating;
  for (std::size_t j = 0; running && j < kJointCount; ++j) {
    const cia301::HeartbeatEntry* e = heartbeat_.find(cfg_.node[j]);
    if (e != nullptr && e->status == cia301::HeartbeatStatus::kTimedOut) {
      fail(DrivesError::kHeartbeatLost, j);
      break;
    }
  }
  switch (state_) {
    case DrivesState::kConfiguring: {
      can::Frame abort{};
      if (sdo_.check_timeout(now_ns, abort)) {
        (void)port_->send(abort);
        abort_code_ = sdo_.abort_code();
        fail(DrivesError::kSdoTimeout, steps_[step_].joint);
        return Status::kOk;
      }
      return state_ == DrivesState::kConfiguring ? advance_configuration(now_ns) : Status::kOk;
    }
    case DrivesState::kActivating:
    case DrivesState::kDeactivating: {
      const cia402::DriveState goal = state_ == DrivesState::kActivating ? cia402::DriveState::kOperationEnabled
                                                                          : cia402::DriveState::kSwitchOnDisabled;
      bool all = true;
      for (std::size_t j = 0; j < kJointCount; ++j) all = all && out.drive[j] == goal;
      if (all) {
        state_ = state_ == DrivesState::kActivating ? DrivesState::kActive : DrivesState::kInactive;
      } else if (now_ns > phase_deadline_ns_) {
        fail(DrivesError::kActivateTimeout, 0);
      }
      return Status::kOk;
    }
    case DrivesState::kActive:
      for (std::size_t j = 0; j < kJointCount; ++j) {
        if (out.drive[j] != cia402::DriveState::kOperationEnabled) {
          fail(DrivesError::kDriveFault, j);
          break;
        }
      }
      return Status::kOk;
    default: return Status::kOk;
  }
}

Status JointDrives::write(std::uint64_t now_ns, const std::array<double, kJointCount>& torque_nm) noexcept {
  if (port_ == nullptr || !configured_ || state_ == DrivesState::kConfiguring) return Status::kOk;  // nothing to drive yet
  Status result = Status::kOk;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const cia402::DriveState ds = cia402::decode_statusword(statusword_[j]);
    switch (state_) {
      case DrivesState::kActivating:
      case DrivesState::kActive:
        controlword_[j] = cia402::next_controlword(ds, cia402::Target::kOperationEnabled, controlword_[j]);
        break;
      case DrivesState::kDeactivating:
      case DrivesState::kInactive:
        controlword_[j] = cia402::next_controlword(ds, cia402::Target::kSwitchOnDisabled, controlword_[j]);
        break;
      default: break;  // kError: keep the controlwords, zero torque; the caller decides
    }
    // The raw bit pattern of the target torque (encode_pdo takes the low 16 / 32 bits).
    std::uint64_t target = 0;
    if (state_ == DrivesState::kActive) {
      Status s = Status::kOk;
      if (torque_fine_) {
        std::int32_t fine = 0;
        s = cia402::torque_to_fine(torque_nm[j], fine);
        target = static_cast<std::uint32_t>(fine);
      } else {
        std::int16_t pm = 0;
        s = cia402::torque_to_per_mille(torque_nm[j], cfg_.rated_torque_mnm[j], pm);
        target = static_cast<std::uint16_t>(pm);
      }
      if (s != Status::kOk && result == Status::kOk) result = s;
    }
    const std::array<std::uint64_t, 2> v = {controlword_[j], target};
    can::Frame f{};
    if (cia301::encode_pdo(rpdo1_, cia301::cob::kRpdo1Base + cfg_.node[j], v, f) != Status::kOk) {
      return Status::kInvalidArgument;
    }
    if (const Status s = send(f); s != Status::kOk) return s;
  }
  can::Frame sync{};
  if (sync_.poll(now_ns, sync)) {
    if (const Status s = send(sync); s != Status::kOk) return s;
  }
  return result;
}

}  // namespace lwrctl::hal
