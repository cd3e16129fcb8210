#include "lwrctl/hal/joint_drives.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia402/objects.hpp"

namespace lwrctl::hal {

namespace {
using cia301::PdoEntry;
namespace obj = cia402::object;
namespace cob = cia301::cob;

constexpr std::uint16_t kDeviceType = 0x1000;             // CiA 301 §7.5.2.1, UNSIGNED32
constexpr std::uint32_t kDeviceProfileMask = 0xFFFFu;     // low 16 bits: device profile number
constexpr std::uint32_t kProfileDrive = 402;              // CiA 402 drives and motion control
constexpr std::uint32_t kProfileMeasuring = 404;          // CiA 404 measuring devices
constexpr std::uint16_t kProducerHeartbeatTime = 0x1017;  // CiA 301 §7.5.2.31, UNSIGNED16 ms
constexpr std::uint8_t kTransmissionEverySync = 1;        // CiA 301 §7.5.2.35 Table 71
constexpr std::uint8_t kSyncCounterOff = 0;               // no SYNC counter (0x1019 = 0)
// The sensor's objects (docs/hal.md "Force sensor node").
constexpr std::uint16_t kSensorForce = 0x2100;   // sub 1..3, INTEGER32 force units
constexpr std::uint16_t kSensorStatus = 0x2101;  // UNSIGNED8
constexpr std::uint8_t kNoSlot = 0xFF;
// The kinds of function code of route_ (joint_drives.hpp), CiA 301 §7.3.3 Table 70. The
// two of the cyclic path (a drive's TPDOs, 16 frames a cycle) first, so handle() tests
// one comparison before the rest.
enum RouteKind : std::uint8_t {
  kRouteJointTpdo1,   // 0x180 of a drive
  kRouteJointTpdo2,   // 0x280 of a drive
  kRouteSensorTpdo1,  // 0x180 of the force sensor
  kRouteSensorTpdo2,  // 0x280 of the force sensor
  kRouteHeartbeat,    // 0x700 NMT error control
  kRouteEmcy,         // 0x080 EMCY
  kRouteSdoTx,        // 0x580 SDO server -> client
  kRouteOther,        // any other function code of one of our nodes: not used
};
// A route byte: slot (bits 0-2) and RouteKind (bits 3-5) of a node of ours on the bus of
// the table (route_ has one table per bus); kWrongBus for one of our nodes' ids on another
// bus; kNoSlot for no node of ours. A drive's TPDO on its own bus is a byte <= 15.
constexpr std::uint8_t kRouteSlotMask = 0x07;
constexpr unsigned kRouteKindShift = 3;
constexpr std::uint8_t kRouteKindMask = 0x07;
constexpr std::uint8_t kWrongBus = 0xFE;
constexpr std::uint8_t kLastJointTpdoRoute = (kRouteJointTpdo2 << kRouteKindShift) | kRouteSlotMask;
static_assert(kSensorSlot <= kRouteSlotMask && kRouteOther <= kRouteKindMask);
static_assert(((kRouteOther << kRouteKindShift) | kRouteSlotMask) < kWrongBus &&
              kWrongBus < kNoSlot);
// A drive's TPDO route (kind 0 or 1): bits 0-3 index joint_rx_layout_.
constexpr std::uint8_t kJointRxLayoutMask = 0x0F;
static_assert(kRouteJointTpdo1 == 0 && kRouteJointTpdo2 == 1 && kRouteKindShift == 3);

bool positive_finite(double v) noexcept { return std::isfinite(v) && v != 0.0; }

// Bit j set when tpdo_seen[j] == 3 (both TPDOs of joint j), j < kJointCount, computed on
// the 8 slot bytes as one word instead of a compare and branch per joint: the bytes are
// 0..3, so "both" is b & (b >> 1) & 1, at bit 8 j. The multiply by the sum of 2^(56 - 7 k),
// k = 0..6, moves bit 8 j to 56 + j (k = j); the other products land on distinct bits
// (8 j - 7 k = 8 j' - 7 k' needs k - k' = 8) outside 56..62, so nothing carries into them.
static_assert(kJointCount + 1 == 8);
std::uint8_t fresh_joints(const std::array<std::uint8_t, kJointCount + 1>& seen) noexcept {
  std::uint64_t w = 0;
  std::memcpy(&w, seen.data(), sizeof w);
  if constexpr (std::endian::native != std::endian::little) {
    w = 0;
    for (std::size_t k = 0; k < 8; ++k) w |= static_cast<std::uint64_t>(seen[k]) << (8 * k);
  }
  const std::uint64_t both = w & (w >> 1) & 0x0101010101010101u;
  constexpr std::uint8_t kJointBits = (1u << kJointCount) - 1u;
  return static_cast<std::uint8_t>((both * 0x0102040810204000u) >> 56) & kJointBits;
}
}  // namespace

DrivePdoMappings drive_pdo_mappings(TorqueObject t) noexcept {
  using cia301::PdoEntry;
  DrivePdoMappings m;
  m.rpdo1.entries[0] = PdoEntry{obj::kControlword, 0, obj::kBits16};
  m.tpdo1.entries[0] = PdoEntry{obj::kStatusword, 0, obj::kBits16};
  m.tpdo1.entries[1] = PdoEntry{obj::kPositionActual, 0, obj::kBits32};
  m.tpdo2.entries[0] = PdoEntry{obj::kVelocityActual, 0, obj::kBits32};
  if (t == TorqueObject::kTargetTorqueFine) {
    // Fine: 16 + 32 + 32 bits of statusword, position and torque actual exceed a classic
    // PDO's 64: torque actual moves next to the velocity.
    m.rpdo1.entries[1] = PdoEntry{obj::kTargetTorqueFine, 0, obj::kBits32};
    m.tpdo2.entries[1] = PdoEntry{obj::kTorqueActualFine, 0, obj::kBits32};
    m.tpdo1.count = 2;
    m.tpdo2.count = 2;
  } else {
    m.rpdo1.entries[1] = PdoEntry{obj::kTargetTorque, 0, obj::kBits16};
    m.tpdo1.entries[2] = PdoEntry{obj::kTorqueActual, 0, obj::kBits16};
    m.tpdo1.count = 3;
    m.tpdo2.count = 1;
  }
  m.rpdo1.count = 2;
  return m;
}

SensorPdoMappings sensor_pdo_mappings() noexcept {
  using cia301::PdoEntry;
  SensorPdoMappings m;
  m.tpdo1.entries[0] = PdoEntry{kSensorForce, 1, obj::kBits32};
  m.tpdo1.entries[1] = PdoEntry{kSensorForce, 2, obj::kBits32};
  m.tpdo1.count = 2;
  m.tpdo2.entries[0] = PdoEntry{kSensorForce, 3, obj::kBits32};
  m.tpdo2.entries[1] = PdoEntry{kSensorStatus, 0, obj::kBits8};
  m.tpdo2.count = 2;
  return m;
}

JointDrivesConfig single_bus(JointDrivesConfig c) noexcept {
  c.bus.fill(0);
  c.sensor.bus = 0;
  c.pdo_format = cia301::PdoFormat::kClassic;
  return c;
}

Status JointDrives::init(can::Port& port, const JointDrivesConfig& cfg) noexcept {
  can::Port* const ports[] = {&port};
  return init(std::span<can::Port* const>(ports), cfg);
}

Status JointDrives::init(std::span<can::Port* const> ports, const JointDrivesConfig& cfg) noexcept {
  state_ = DrivesState::kUnconfigured;
  if (ports.empty() || ports.size() > kMaxBuses) return Status::kInvalidArgument;
  for (can::Port* p : ports) {
    if (p == nullptr) return Status::kInvalidArgument;
  }
  const bool sensor = cfg.sensor.node != 0;
  for (std::size_t j = 0; j < kJointCount; ++j) {
    if (!cia301::is_valid_node_id(cfg.node[j]) || cfg.bus[j] >= ports.size() ||
        cfg.rated_torque_mnm[j] == 0 || !positive_finite(cfg.increments_per_rad[j]) ||
        !positive_finite(cfg.velocity_units_per_rad_s[j])) {
      return Status::kInvalidArgument;
    }
    for (std::size_t k = 0; k < j; ++k) {
      if (cfg.node[k] == cfg.node[j]) return Status::kInvalidArgument;
    }
    if (sensor && cfg.sensor.node == cfg.node[j]) return Status::kInvalidArgument;
  }
  if (sensor && (!cia301::is_valid_node_id(cfg.sensor.node) || cfg.sensor.bus >= ports.size() ||
                 !positive_finite(cfg.sensor.newton_per_unit))) {
    return Status::kInvalidArgument;
  }
  if (cfg.cycle_ns == 0 || cfg.heartbeat_timeout_ns == 0) return Status::kInvalidArgument;
  auto valid_object = [](TorqueObject t) {
    return t == TorqueObject::kTargetTorquePerMille || t == TorqueObject::kTargetTorqueFine;
  };
  if (!valid_object(cfg.torque_object)) return Status::kInvalidArgument;
  for (std::size_t s = 0; s < cfg.per_node.size(); ++s) {
    const NodeSettings& n = cfg.per_node[s];
    // A node's heartbeat timeout below one cycle could not see a single heartbeat
    // between two reads; the sensor has no torque object.
    if (n.heartbeat_timeout_ns != 0 && n.heartbeat_timeout_ns < cfg.cycle_ns)
      return Status::kInvalidArgument;
    if (n.torque_object_set && (s >= kJointCount || !valid_object(n.torque_object)))
      return Status::kInvalidArgument;
  }
  if (cfg.pdo_format != cia301::PdoFormat::kClassic &&
      cfg.pdo_format != cia301::PdoFormat::kFdBrs) {
    return Status::kInvalidArgument;
  }
  ports_ = {};
  port_count_ = ports.size();
  for (std::size_t b = 0; b < port_count_; ++b) ports_[b] = ports[b];
  cfg_ = cfg;
  slot_of_node_.fill(kNoSlot);
  for (std::size_t s = 0; s < kSlots; ++s) {
    if (s < kJointCount || sensor) slot_of_node_[slot_node(s)] = static_cast<std::uint8_t>(s);
  }
  build_routes();
  for (std::size_t j = 0; j < kJointCount; ++j)
    torque_fine_[j] = torque_object_of(cfg, j) == TorqueObject::kTargetTorqueFine;
  for (std::size_t k = 0; k < 2; ++k) {
    const DrivePdoMappings m = drive_pdo_mappings(k == 1 ? TorqueObject::kTargetTorqueFine
                                                         : TorqueObject::kTargetTorquePerMille);
    cia301::PdoMapping &r = rpdo1_[k], &t1 = tpdo1_[k], &t2 = tpdo2_[k];
    r = m.rpdo1;
    t1 = m.tpdo1;
    t2 = m.tpdo2;
    if (cia301::make_layout(r, rpdo1_layout_[k]) != Status::kOk ||
        cia301::make_layout(t1, tpdo1_layout_[k]) != Status::kOk ||
        cia301::make_layout(t2, tpdo2_layout_[k]) != Status::kOk) {
      return Status::kInvalidArgument;
    }
  }
  const SensorPdoMappings sm = sensor_pdo_mappings();
  sensor_tpdo1_ = sm.tpdo1;
  sensor_tpdo2_ = sm.tpdo2;
  if (cia301::make_layout(sensor_tpdo1_, sensor_tpdo1_layout_) != Status::kOk ||
      cia301::make_layout(sensor_tpdo2_, sensor_tpdo2_layout_) != Status::kOk) {
    return Status::kInvalidArgument;
  }
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const std::size_t k = torque_fine_[j] ? 1 : 0;
    joint_rx_layout_[j | (kRouteJointTpdo1 << kRouteKindShift)] = tpdo1_layout_[k];
    joint_rx_layout_[j | (kRouteJointTpdo2 << kRouteKindShift)] = tpdo2_layout_[k];
  }
  heartbeat_ = {};
  heartbeat_index_.fill(cia301::kMaxHeartbeatNodes);
  for (std::size_t s = 0; s < kSlots; ++s) {
    if (s == kSensorSlot && !sensor) continue;
    if (heartbeat_.configure(slot_node(s), heartbeat_timeout_of(cfg, s)) != Status::kOk)
      return Status::kInvalidArgument;
  }
  for (std::size_t s = 0; s < kSlots; ++s) heartbeat_index_[s] = heartbeat_.index_of(slot_node(s));
  heartbeat_settled_ = false;
  statusword_ = {};
  drive_state_.fill(cia402::decode_statusword(0));
  controlword_ = {};
  tpdo_seen_ = {};
  fb_ = {};
  counters_ = {};
  error_ = DrivesError::kNone;
  failure_ = {};
  configured_ = false;
  state_ = DrivesState::kInitialized;
  return Status::kOk;
}

void JointDrives::fail(DrivesError e, std::size_t joint) noexcept {
  state_ = DrivesState::kError;
  error_ = e;
  error_joint_ = joint;
}

void JointDrives::fail_step(DrivesError e, std::uint32_t value) noexcept {
  const Step& st = steps_[step_];
  failure_ =
      ConfigFailure{st.write.index, st.write.sub,  st.upload, st.upload ? value : st.write.value,
                    st.expect,      st.expect_mask};
  fail(e, st.slot);
}

Status JointDrives::send_nmt(cia301::NmtCommand c) noexcept {
  for (std::size_t s = 0; s < kSlots; ++s) {
    if (s == kSensorSlot && !has_sensor()) continue;
    can::Frame f{};
    if (cia301::encode_nmt(c, slot_node(s), f) != Status::kOk) return Status::kInvalidArgument;
    if (const Status st = send(slot_bus(s), f); st != Status::kOk) return st;
  }
  return Status::kOk;
}

Status JointDrives::add_pdo_steps(std::uint8_t slot, const cia301::PdoConfig& p) noexcept {
  std::array<cia301::SdoWrite, cia301::kMaxPdoConfigSteps> w{};
  std::size_t n = 0;
  if (cia301::pdo_config_steps(p, w, n) != Status::kOk) return Status::kInvalidArgument;
  for (std::size_t i = 0; i < n; ++i) steps_[step_count_++] = Step{slot, false, w[i], 0, 0};
  return Status::kOk;
}

Status JointDrives::build_steps() noexcept {
  step_count_ = 0;
  step_ = 0;
  for (std::size_t s = 0; s < kSlots; ++s) {
    if (s == kSensorSlot && !has_sensor()) continue;
    const std::uint8_t node = slot_node(s);
    const auto slot = static_cast<std::uint8_t>(s);
    const bool drive = s < kJointCount;
    // Device type first: a node that is not the expected device gets no writes.
    steps_[step_count_++] = Step{slot,
                                 true,
                                 {kDeviceType, 0, 0, 4},
                                 drive ? kProfileDrive : kProfileMeasuring,
                                 kDeviceProfileMask};
    if (drive) {
      steps_[step_count_++] = Step{slot,
                                   false,
                                   {obj::kModesOfOperation, 0,
                                    static_cast<std::uint32_t>(cia402::Mode::kCyclicSyncTorque), 1},
                                   0,
                                   0};
      const std::size_t k = torque_fine_[slot] ? 1 : 0;
      const cia301::PdoConfig pdos[] = {
          {cia301::PdoDirection::kRpdo, 1, cob::kRpdo1Base + node, kTransmissionEverySync,
           rpdo1_[k]},
          {cia301::PdoDirection::kTpdo, 1, cob::kTpdo1Base + node, kTransmissionEverySync,
           tpdo1_[k]},
          {cia301::PdoDirection::kTpdo, 2, cob::kTpdo1Base + cob::kPdoStep + node,
           kTransmissionEverySync, tpdo2_[k]},
      };
      for (const cia301::PdoConfig& p : pdos) {
        if (add_pdo_steps(slot, p) != Status::kOk) return Status::kInvalidArgument;
      }
    } else {
      const cia301::PdoConfig pdos[] = {
          {cia301::PdoDirection::kTpdo, 1, cob::kTpdo1Base + node, kTransmissionEverySync,
           sensor_tpdo1_},
          {cia301::PdoDirection::kTpdo, 2, cob::kTpdo1Base + cob::kPdoStep + node,
           kTransmissionEverySync, sensor_tpdo2_},
      };
      for (const cia301::PdoConfig& p : pdos) {
        if (add_pdo_steps(slot, p) != Status::kOk) return Status::kInvalidArgument;
      }
    }
    steps_[step_count_++] =
        Step{slot, false, {kProducerHeartbeatTime, 0, cfg_.heartbeat_producer_ms, 2}, 0, 0};
  }
  return Status::kOk;
}

Status JointDrives::configure(std::uint64_t now_ns) noexcept {
  if (state_ != DrivesState::kInitialized && state_ != DrivesState::kInactive &&
      state_ != DrivesState::kError) {
    return Status::kBadCommand;
  }
  if (build_steps() != Status::kOk) return Status::kInvalidArgument;
  sdo_ = {};
  error_ = DrivesError::kNone;
  abort_code_ = 0;
  failure_ = {};
  state_ = DrivesState::kConfiguring;
  // PDO mapping may only change in pre-operational (CiA 301 §7.3.2.2 Table 76).
  if (const Status s = send_nmt(cia301::NmtCommand::kEnterPreOperational); s != Status::kOk)
    return s;
  return advance_configuration(now_ns);
}

Status JointDrives::advance_configuration(std::uint64_t now_ns) noexcept {
  if (sdo_.busy()) return Status::kOk;
  if (step_ == step_count_) {
    if (const Status s = send_nmt(cia301::NmtCommand::kStart); s != Status::kOk) return s;
    for (std::size_t j = 0; j < kJointCount; ++j)
      controlword_[j] = cia402::controlword::kCmdDisableVoltage;
    for (std::size_t b = 0; b < port_count_; ++b) {
      if (sync_[b].configure(cfg_.cycle_ns, kSyncCounterOff, now_ns, cfg_.pdo_format) !=
          Status::kOk) {
        return Status::kInvalidArgument;
      }
    }
    started_ns_ = now_ns;
    started_ = {};
    heartbeat_settled_ = false;
    configured_ = true;
    state_ = DrivesState::kInactive;
    return Status::kOk;
  }
  const Step& st = steps_[step_];
  const std::uint8_t node = slot_node(st.slot);
  can::Frame req{};
  const Status s =
      st.upload ? sdo_.start_upload(node, st.write.index, st.write.sub, now_ns,
                                    sdo_timeout_of(cfg_, st.slot), req)
                : sdo_.start_download(node, st.write.index, st.write.sub, st.write.value,
                                      st.write.size, now_ns, sdo_timeout_of(cfg_, st.slot), req);
  if (s != Status::kOk) return s;
  return send(slot_bus(st.slot), req);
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

void JointDrives::handle_sdo(const can::Frame& f) noexcept {
  can::Frame abort{};
  const Step& st = steps_[step_];
  switch (sdo_.on_frame(f, abort)) {
    case cia301::SdoRx::kIgnored:
      ++counters_.unknown_id;
      return;  // not the node we wait for
    case cia301::SdoRx::kCompleted:
      if (st.upload && (sdo_.value() & st.expect_mask) != st.expect) {
        abort_code_ = 0;
        fail_step(DrivesError::kWrongDevice, sdo_.value());
        return;
      }
      ++step_;
      return;
    case cia301::SdoRx::kServerAborted:
      abort_code_ = sdo_.abort_code();
      fail_step(DrivesError::kSdoAbort, 0);
      return;
    case cia301::SdoRx::kProtocolError:
      abort_code_ = sdo_.abort_code();
      (void)ports_[slot_bus(st.slot)]->send(abort);
      ++counters_.malformed;
      fail_step(DrivesError::kSdoProtocol, 0);
      return;
  }
}

void JointDrives::build_routes() noexcept {
  for (auto& table : route_) table.fill(kNoSlot);
  for (std::uint32_t id = 0; id <= can::kMaxStandardId; ++id) {
    const std::uint32_t node = id & cia301::kNodeIdMask;
    const std::uint32_t function = id & ~static_cast<std::uint32_t>(cia301::kNodeIdMask);
    const std::uint8_t slot = node == 0 ? kNoSlot : slot_of_node_[node];
    if (slot == kNoSlot) continue;
    const bool sensor = slot == kSensorSlot;
    RouteKind kind = kRouteOther;
    switch (function) {
      case cob::kHeartbeatBase:
        kind = kRouteHeartbeat;
        break;
      case cob::kEmcyBase:
        kind = kRouteEmcy;
        break;
      case cob::kSdoTxBase:
        kind = kRouteSdoTx;
        break;
      case cob::kTpdo1Base:
        kind = sensor ? kRouteSensorTpdo1 : kRouteJointTpdo1;
        break;
      case cob::kTpdo1Base + cob::kPdoStep:
        kind = sensor ? kRouteSensorTpdo2 : kRouteJointTpdo2;
        break;
      default:
        break;
    }
    for (std::size_t b = 0; b < kMaxBuses; ++b) {
      route_[b][id] = b == slot_bus(slot)
                          ? static_cast<std::uint8_t>(slot | (kind << kRouteKindShift))
                          : kWrongBus;
    }
  }
  for (std::size_t s = 0; s < kSlots; ++s) bus_of_slot_[s] = static_cast<std::uint8_t>(slot_bus(s));
  // Per bus, its slots' bytes of tpdo_seen_ all ones, in tpdo_seen_'s memory order.
  for (std::size_t b = 0; b < kMaxBuses; ++b) {
    std::array<std::uint8_t, kSlots> bytes{};
    for (std::size_t s = 0; s < kSlots; ++s) bytes[s] = bus_of_slot_[s] == b ? 0xFF : 0x00;
    std::memcpy(&slots_of_bus_[b], bytes.data(), sizeof slots_of_bus_[b]);
  }
}

// Dispatch by COB-ID (CiA 301 §7.3.3 pre-defined connection set): function code and
// node-ID pick the one decoder that can apply (route_, one table load), so a cycle's 16
// TPDOs cost one lookup each rather than a scan over every joint's mappings. Inline
// into read()'s loop (its only caller): a call per frame (saving and restoring six
// registers, moving four arguments) cost about a third of the frame's work. A drive's
// TPDO is decoded here; every other frame goes to handle_other().
[[gnu::always_inline]] inline void JointDrives::handle(std::size_t bus, const can::Frame& f,
                                                       std::uint64_t now_ns,
                                                       cia301::PdoFormat format,
                                                       JointFeedback& out) noexcept {
  // An 11-bit identifier (no bit above 0x7FF, IDE clear; one test for both).
  static_assert(can::kMaxStandardId == (1u << 11) - 1u);
  const bool standard = ((f.id >> 11) | (f.flags & can::flag::kExtended)) == 0;
  const std::uint8_t route = standard ? route_[bus][f.id] : kNoSlot;
  if (route > kLastJointTpdoRoute) {
    handle_other(route, f, now_ns, out);
    return;
  }
  const auto kind = static_cast<RouteKind>(route >> kRouteKindShift);
  const std::size_t j = route & kRouteSlotMask;
  const bool first = kind == kRouteJointTpdo1;
  // The payload word, then each mapped entry by its offset and mask (pdo_entry: 0 past
  // the mapping's entries; the mappings are this facade's own, init() set their layouts).
  // Route bits 0-3 are slot + 8 x kind here: the joint's layout of this TPDO, one index.
  std::uint64_t w = 0;
  const bool fine = torque_fine_[j];
  const cia301::PdoLayout& m = joint_rx_layout_[route & kJointRxLayoutMask];
  if (cia301::pdo_payload(m, f.id, f, format, w) != Status::kOk) {
    ++counters_.malformed;
    return;
  }
  if (first) {
    const auto sw = static_cast<std::uint16_t>(cia301::pdo_entry(m, w, 0));
    if (sw != statusword_[j]) {
      statusword_[j] = sw;
      drive_state_[j] = cia402::decode_statusword(sw);
    }
    out.q[j] = static_cast<double>(cia301::sign_extend(cia301::pdo_entry(m, w, 1), 32)) /
               cfg_.increments_per_rad[j];
    if (!fine) {
      out.tau[j] = cia402::per_mille_to_torque(
          static_cast<std::int16_t>(cia301::sign_extend(cia301::pdo_entry(m, w, 2), 16)),
          cfg_.rated_torque_mnm[j]);
    }
  } else {
    out.qd[j] = static_cast<double>(cia301::sign_extend(cia301::pdo_entry(m, w, 0), 32)) /
                cfg_.velocity_units_per_rad_s[j];
    if (fine)
      out.tau[j] = cia402::fine_to_torque(
          static_cast<std::int32_t>(cia301::sign_extend(cia301::pdo_entry(m, w, 1), 32)));
  }
  const std::uint8_t bit = first ? 1u : 2u;
  if ((tpdo_seen_[j] & bit) != 0) ++counters_.duplicate_pdo;
  tpdo_seen_[j] = static_cast<std::uint8_t>(tpdo_seen_[j] | bit);
}

// The frames of handle() other than a drive's TPDO on its bus: none of our nodes (or not
// an 11-bit id), the wrong bus, heartbeats, EMCY, SDO responses, the sensor's TPDOs.
void JointDrives::handle_other(std::uint8_t route, const can::Frame& f, std::uint64_t now_ns,
                               JointFeedback& out) noexcept {
  if (route == kNoSlot) {
    ++counters_.unknown_id;
    return;
  }
  if (route == kWrongBus) {
    ++counters_.wrong_bus;
    return;
  }
  const auto kind = static_cast<RouteKind>((route >> kRouteKindShift) & kRouteKindMask);
  switch (kind) {
    case kRouteHeartbeat:
      heartbeat_settled_ = false;
      if (heartbeat_.on_frame(f, now_ns) != Status::kOk) ++counters_.malformed;
      return;
    case kRouteEmcy:
      if (emcy_.on_frame(f) != Status::kOk) ++counters_.malformed;
      return;
    case kRouteSdoTx:
      if (state_ == DrivesState::kConfiguring) {
        handle_sdo(f);
      } else {
        ++counters_.unknown_id;
      }
      return;
    case kRouteOther:
      ++counters_.unknown_id;
      return;
    case kRouteJointTpdo1:
    case kRouteJointTpdo2:
      return;  // decoded by handle() (not reached)
    case kRouteSensorTpdo1:
    case kRouteSensorTpdo2:
      break;
  }
  const bool first = kind == kRouteSensorTpdo1;
  const cia301::PdoLayout& m = first ? sensor_tpdo1_layout_ : sensor_tpdo2_layout_;
  std::uint64_t w = 0;
  if (cia301::pdo_payload(m, f.id, f, cfg_.pdo_format, w) != Status::kOk) {
    ++counters_.malformed;
    return;
  }
  const double k = cfg_.sensor.newton_per_unit;
  const auto force = [&](std::size_t i) {
    return k * static_cast<double>(cia301::sign_extend(cia301::pdo_entry(m, w, i), 32));
  };
  if (first) {
    out.tip_force[0] = force(0);
    out.tip_force[1] = force(1);
  } else {
    out.tip_force[2] = force(0);
    out.sensor_status = static_cast<std::uint8_t>(cia301::pdo_entry(m, w, 1));
  }
  const std::uint8_t bit = first ? 1u : 2u;
  if ((tpdo_seen_[kSensorSlot] & bit) != 0) ++counters_.duplicate_pdo;
  tpdo_seen_[kSensorSlot] = static_cast<std::uint8_t>(tpdo_seen_[kSensorSlot] | bit);
}

Status JointDrives::read(std::uint64_t now_ns, JointFeedback& out) noexcept {
  if (port_count_ == 0) return Status::kBadCommand;
  // Read once: handle()'s stores (bytes among them) could alias cfg_ for the compiler.
  const cia301::PdoFormat format = cfg_.pdo_format;
  for (std::size_t b = 0; b < port_count_; ++b) {
    for (;;) {
      const std::size_t n = ports_[b]->poll(rx_);
      for (std::size_t i = 0; i < n; ++i) handle(b, rx_[i], now_ns, format, fb_);
      if (n < rx_.size()) break;
    }
  }
  fb_.drive = drive_state_;  // one block copy
  fb_.fresh = fresh_joints(tpdo_seen_);
  fb_.force_fresh = has_sensor() && tpdo_seen_[kSensorSlot] == 3u;
  out = fb_;
  if (heartbeat_.check(now_ns) != 0) heartbeat_settled_ = false;
  // A node silent for longer than its timeout is lost once the drives are running
  // (during configuration the SDO timeout covers a silent drive). Scanning the status
  // rather than check()'s count also catches a timeout that happened while configuring.
  // A node that is heard but no longer operational (stopped by another master, reset,
  // back in pre-operational) sends no PDOs: the same loss, reported as
  // kNodeNotOperational. A node counts as started with its first heartbeat saying
  // operational after the NMT start (heartbeats it sent before it took the start may
  // still say pre-operational); one that reports stopped, or does not confirm within the
  // heartbeat timeout, did not start.
  const bool running = state_ == DrivesState::kInactive || state_ == DrivesState::kActivating ||
                       state_ == DrivesState::kActive || state_ == DrivesState::kDeactivating;
  bool all_started = true, clean = true;
  for (std::size_t s = 0; running && !heartbeat_settled_ && s < kSlots; ++s) {
    if (s == kSensorSlot && !has_sensor()) continue;
    const cia301::HeartbeatEntry* e = heartbeat_.at(heartbeat_index_[s]);  // find(slot_node(s))
    if (e == nullptr) continue;
    if (e->status == cia301::HeartbeatStatus::kTimedOut) {
      fail(DrivesError::kHeartbeatLost, s);
      clean = false;
      break;
    }
    const bool heard_since_start =
        e->status == cia301::HeartbeatStatus::kAlive && e->last_ns > started_ns_;
    if (heard_since_start && e->state == cia301::NmtState::kOperational) started_[s] = true;
    const bool lost = started_[s] ? heard_since_start && e->state != cia301::NmtState::kOperational
                                  : (heard_since_start && e->state == cia301::NmtState::kStopped) ||
                                        now_ns > started_ns_ + heartbeat_timeout_of(cfg_, s);
    if (lost) {
      fail(DrivesError::kNodeNotOperational, s);
      clean = false;
      break;
    }
    all_started = all_started && started_[s];
  }
  if (running && !heartbeat_settled_) heartbeat_settled_ = clean && all_started;
  switch (state_) {
    case DrivesState::kConfiguring: {
      can::Frame abort{};
      if (sdo_.check_timeout(now_ns, abort)) {
        (void)ports_[slot_bus(steps_[step_].slot)]->send(abort);
        abort_code_ = sdo_.abort_code();
        fail_step(DrivesError::kSdoTimeout, 0);
        return Status::kOk;
      }
      return state_ == DrivesState::kConfiguring ? advance_configuration(now_ns) : Status::kOk;
    }
    case DrivesState::kActivating:
    case DrivesState::kDeactivating: {
      const cia402::DriveState goal = state_ == DrivesState::kActivating
                                          ? cia402::DriveState::kOperationEnabled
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
    default:
      return Status::kOk;
  }
}

Status JointDrives::write(std::uint64_t now_ns,
                          const std::array<double, kJointCount>& torque_nm) noexcept {
  if (port_count_ == 0 || !configured_ || state_ == DrivesState::kConfiguring)
    return Status::kOk;  // nothing to drive yet
  // The phase decides, for every joint alike, where the controlwords lead and whether
  // torque is applied.
  bool steer = true;
  cia402::Target goal = cia402::Target::kOperationEnabled;
  switch (state_) {
    case DrivesState::kActivating:
    case DrivesState::kActive:
      break;
    case DrivesState::kDeactivating:
    case DrivesState::kInactive:
      goal = cia402::Target::kSwitchOnDisabled;
      break;
    default:
      steer = false;  // kError: keep the controlwords, zero torque; the caller decides
      break;
  }
  const bool apply = state_ == DrivesState::kActive;
  const cia301::PdoFormat format = cfg_.pdo_format;  // once (see read())
  Status result = Status::kOk;
  can::Frame f{};  // one frame for every RPDO (encode_pdo_into) and then the SYNC
  for (std::size_t j = 0; j < kJointCount; ++j) {
    // drive_state_[j] is decode_statusword(statusword_[j]), kept by read().
    if (steer) controlword_[j] = cia402::next_controlword(drive_state_[j], goal, controlword_[j]);
    // The raw bit pattern of the target torque (encode_pdo takes the low 16 / 32 bits).
    std::uint64_t target = 0;
    if (apply) {
      Status s = Status::kOk;
      if (torque_fine_[j]) {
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
    if (cia301::encode_pdo_into(rpdo1_layout_[torque_fine_[j] ? 1 : 0],
                                cob::kRpdo1Base + cfg_.node[j], v, f, format) != Status::kOk) {
      return Status::kInvalidArgument;
    }
    if (const Status s = send(cfg_.bus[j], f); s != Status::kOk) return s;
  }
  // One SYNC per write(), i.e. per control cycle: the SYNC belongs to the cycle whose
  // RPDOs it makes the drives apply. A time-driven producer would skip a cycle's SYNC
  // whenever a host loop's write came a little early or, after a late cycle, skip the
  // next one; the drives would then answer fewer SYNCs than the controller ran cycles.
  for (std::size_t b = 0; b < port_count_; ++b) {
    if (sync_[b].poll(std::max(now_ns, sync_[b].next_due()), f)) {  // poll sets all of f
      if (const Status s = send(b, f); s != Status::kOk) return s;
      // A new cycle's feedback starts: the TPDOs of this SYNC make a node fresh again
      // (the bus's slots cleared at once, as one word).
      std::uint64_t seen = 0;
      std::memcpy(&seen, tpdo_seen_.data(), sizeof seen);
      seen &= ~slots_of_bus_[b];
      std::memcpy(tpdo_seen_.data(), &seen, sizeof seen);
    }
  }
  return result;
}

}  // namespace lwrctl::hal
