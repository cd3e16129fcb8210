#pragma once
// The joint-drives facade (issue 9 §3): one object owning the CANopen master for the 7
// joint drives of the arm and its tip force sensor, on one or two CAN ports. Lifecycle in
// the style of ros2_control's hardware interface: init -> configure -> activate -> (read /
// write every cycle) -> deactivate. Non-blocking throughout: configure() and activate()
// only start a phase; read() advances it with the frames that arrived, so a phase takes
// several cycles. Time is an input of every call (no clock reads), everything is fixed size.
//
// Buses: JointDrivesConfig::bus puts each drive (and the sensor) on port 0 or 1. The
// default, two CAN FD buses at 1 / 5 Mbit/s with joints 1-4 on bus 0 and joints 5-7 and
// the sensor on bus 1, is the layout that fits the 1 ms cycle under 70 % load (docs/hal.md
// "Bus budget"); each bus has its own SYNC. One port with every node on it is the
// `single_bus()` configuration (classic CAN, for tests and benches; 2.9 ms of frames per cycle).
//
// What it sets up on every node (CiA 301 / CiA 402), one SDO transfer at a time:
//  - NMT enter pre-operational (PDO mapping may only change there, CiA 301 §7.3.2.2),
//  - reads 0x1000 device type and checks the profile (402 drives, 404 the sensor),
//  - drives: 0x6060 modes of operation = 10 (cyclic synchronous torque, CiA 402-2),
//  - drives, the PDOs by JointDrivesConfig::torque_object, or the drive's own in
//    JointDrivesConfig::per_node (each PDO at most 64 bits):
//      per mille (0x6071 / 0x6077, CiA 402, any drive):
//        RPDO1 (0x200 + node, synchronous): controlword 0x6040, target torque 0x6071 (32 bits),
//        TPDO1 (0x180 + node, every SYNC): statusword 0x6041, position actual 0x6064,
//          torque actual 0x6077 (64 bits); TPDO2 (0x280 + node): velocity actual 0x606C (32);
//      fine (0x2071 / 0x2077, the arm's drives, manufacturer-specific INTEGER32, 0.1 mN m):
//        RPDO1: controlword, target torque 0x2071 (48 bits),
//        TPDO1: statusword, position actual (48 bits); TPDO2: velocity actual,
//          torque actual 0x2077 (64 bits) — 16 + 32 + 32 bits do not fit one TPDO,
//  - sensor: TPDO1 (0x180 + node): force x, y 0x2100 sub 1-2; TPDO2 (0x280 + node):
//      force z 0x2100 sub 3, status 0x2101 (INTEGER32 force units, ForceSensorConfig),
//  - 0x1017 producer heartbeat time, then NMT start.
// PDOs and SYNC go in JointDrivesConfig::pdo_format (classic, or FD with bit rate switch).
// Every cycle write() sends the 7 RPDOs, then one SYNC per bus (one per call: write() is
// called once per control cycle) (CiA 301 §7.2.2.3:
// synchronous RPDO data is applied at the next SYNC, so the drives act on this cycle's
// torques).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "lwrctl/hal/can/port.hpp"
#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sync.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal {

inline constexpr std::size_t kJointCount = 7;
inline constexpr std::size_t kMaxBuses = 2;
// error_joint() of a failure of the force sensor node.
inline constexpr std::size_t kSensorSlot = kJointCount;

// The torque objects the facade maps (issue 9 §2, docs/hal.md "Torque resolution").
enum class TorqueObject : std::uint8_t {
  kTargetTorquePerMille,  // 0x6071 / 0x6077, CiA 402: INTEGER16 per mille of 0x6076
  kTargetTorqueFine,      // 0x2071 / 0x2077, manufacturer-specific: INTEGER32 in 0.1 mN m
};

// The tip force/torque sensor node (docs/hal.md "Force sensor node").
struct ForceSensorConfig {
  std::uint8_t node{8};          // 1..127; 0: no sensor on this facade
  std::uint8_t bus{1};           // port index
  double newton_per_unit{1e-3};  // 0x2100 scaling: INTEGER32 in mN
};

// One node's settings that may differ from the facade-wide ones (JointDrivesConfig::per_node).
struct NodeSettings {
  std::uint64_t heartbeat_timeout_ns{0};  // consumer side; 0: JointDrivesConfig's
  std::uint64_t sdo_timeout_ns{0};        // 0: JointDrivesConfig's
  // Drives only (the sensor has no torque object): when set, this drive's PDOs map
  // torque_object instead of JointDrivesConfig::torque_object.
  bool torque_object_set{false};
  TorqueObject torque_object{TorqueObject::kTargetTorquePerMille};
};

struct JointDrivesConfig {
  std::array<std::uint8_t, kJointCount> node{1, 2, 3, 4, 5, 6, 7};
  // Port index of each drive (< the number of ports given to init()).
  std::array<std::uint8_t, kJointCount> bus{0, 0, 0, 0, 1, 1, 1};
  cia301::PdoFormat pdo_format{cia301::PdoFormat::kFdBrs};
  ForceSensorConfig sensor{};
  std::array<std::uint32_t, kJointCount> rated_torque_mnm{};  // 0x6076 of each drive, mN m
  std::array<double, kJointCount> increments_per_rad{};  // 0x6064 scaling (encoder x gear / 2 pi)
  std::array<double, kJointCount>
      velocity_units_per_rad_s{};  // 0x606C scaling (drive's velocity unit)
  // Per mille works with every CiA 402 drive, at a step of rated / 1000 (0.176 N m for
  // 176 N m); fine (0.1 mN m steps) needs the 0x2071 / 0x2077 objects of the arm's drives.
  TorqueObject torque_object{TorqueObject::kTargetTorquePerMille};
  std::uint64_t cycle_ns{1'000'000};                // SYNC period
  std::uint16_t heartbeat_producer_ms{20};          // written to 0x1017
  std::uint64_t heartbeat_timeout_ns{100'000'000};  // consumer side
  std::uint64_t sdo_timeout_ns{50'000'000};
  std::uint64_t activate_timeout_ns{1'000'000'000};  // walk to operation enabled
  // Per node, what differs from the facade-wide values above (a bus file's per-node keys,
  // in the manner of ros2_canopen's per-node `heartbeat_timeout` / `sdo_timeout_ms`):
  // index j for joint j, kSensorSlot for the sensor. Zero or unset: the facade-wide value.
  std::array<NodeSettings, kJointCount + 1> per_node{};
};

// The values the facade uses for slot s (joint index, or kSensorSlot) / joint j.
[[nodiscard]] constexpr std::uint64_t heartbeat_timeout_of(const JointDrivesConfig& c,
                                                           std::size_t s) noexcept {
  const std::uint64_t v = s < c.per_node.size() ? c.per_node[s].heartbeat_timeout_ns : 0;
  return v != 0 ? v : c.heartbeat_timeout_ns;
}
[[nodiscard]] constexpr std::uint64_t sdo_timeout_of(const JointDrivesConfig& c,
                                                     std::size_t s) noexcept {
  const std::uint64_t v = s < c.per_node.size() ? c.per_node[s].sdo_timeout_ns : 0;
  return v != 0 ? v : c.sdo_timeout_ns;
}
[[nodiscard]] constexpr TorqueObject torque_object_of(const JointDrivesConfig& c,
                                                      std::size_t j) noexcept {
  return j < kJointCount && c.per_node[j].torque_object_set ? c.per_node[j].torque_object
                                                            : c.torque_object;
}

// The PDO mappings init() writes (CiA 301 §7.4.7): a drive's RPDO1 (controlword, target
// torque), TPDO1 and TPDO2 (statusword, position, velocity, torque actual) for its torque
// object, and the force sensor's TPDO1 and TPDO2 (force x, y / force z, status). One
// definition, for the facade and for tools that decode its bus logs.
struct DrivePdoMappings {
  cia301::PdoMapping rpdo1{}, tpdo1{}, tpdo2{};
};
[[nodiscard]] DrivePdoMappings drive_pdo_mappings(TorqueObject t) noexcept;
struct SensorPdoMappings {
  cia301::PdoMapping tpdo1{}, tpdo2{};
};
[[nodiscard]] SensorPdoMappings sensor_pdo_mappings() noexcept;

// Every drive and the sensor on port 0, classic frames (one bus: for rigs and benches;
// 2.9 ms of frames per cycle at 1 Mbit/s, so not for a 1 kHz arm).
[[nodiscard]] JointDrivesConfig single_bus(JointDrivesConfig c = {}) noexcept;

enum class DrivesState : std::uint8_t {
  kUnconfigured,  // before init()
  kInitialized,   // port and config accepted
  kConfiguring,   // SDO configuration running (advanced by read())
  kInactive,      // drives operational (NMT), power stage off (switch on disabled)
  kActivating,    // walking every drive to operation enabled
  kActive,        // torque control
  kDeactivating,  // walking every drive back to switch on disabled
  kError,         // see error(); write() sends zero torque; deactivate() or configure() again
};

enum class DrivesError : std::uint8_t {
  kNone,
  kSdoAbort,  // a drive refused a configuration write: abort_code(), config_failure()
  kSdoTimeout,
  kSdoProtocol,
  kHeartbeatLost,
  kDriveFault,  // a drive left operation enabled while active (fault / quick stop)
  kActivateTimeout,
  kPortError,    // send() failed (queue full, bus-off)
  kWrongDevice,  // 0x1000 device type is not the expected profile (402 / 404): config_failure()
  kNodeNotOperational,  // a node's heartbeat reports a state other than operational while running
};

struct JointFeedback {
  std::array<double, kJointCount> q{};    // rad
  std::array<double, kJointCount> qd{};   // rad/s
  std::array<double, kJointCount> tau{};  // N m (torque actual)
  std::array<cia402::DriveState, kJointCount> drive{};
  // bit j: both TPDOs of joint j (statusword, position, velocity, torque) arrived since
  // the facade sent the last SYNC on the joint's bus (several read()s within one cycle
  // accumulate); a joint whose bit is clear holds its last values.
  std::uint8_t fresh{0};
  std::array<double, 3> tip_force{};  // N, sensor frame
  std::uint8_t sensor_status{0};      // 0x2101: bit 0 saturated, bit 1 sample not finite
  bool force_fresh{false};            // both sensor TPDOs arrived since the last SYNC
};

// The configuration step that failed (errors kSdoAbort, kSdoTimeout, kSdoProtocol,
// kWrongDevice): its object and, for a checked upload (0x1000 device type), the value the
// node returned against the one expected under the mask. For the error message: a
// refusal names the object and the abort code, a wrong device what it answered.
struct ConfigFailure {
  std::uint16_t index{0};
  std::uint8_t sub{0};
  bool upload{false};
  std::uint32_t value{0};     // download: the value written; checked upload: the value read
  std::uint32_t expected{0};  // checked upload: (value & mask) had to equal this
  std::uint32_t mask{0};
};

// Frames the facade received and did not use, by reason (nothing is dropped silently).
struct FacadeCounters {
  std::uint32_t unknown_id{0};     // no node of this facade sends that COB-ID (or not now)
  std::uint32_t malformed{0};      // a PDO / heartbeat / EMCY / SDO of ours that did not decode
  std::uint32_t wrong_bus{0};      // a frame of one of our nodes on the other port
  std::uint32_t duplicate_pdo{0};  // a TPDO arriving twice in one cycle (the later one wins)
};

class JointDrives {
 public:
  // kInvalidArgument for no port or a null one, more than kMaxBuses ports, a bus index
  // without a port, a node outside 1..127, duplicate nodes (sensor included), rated
  // torque 0, a non-finite or zero scaling, cycle 0, an unknown torque object or format.
  [[nodiscard]] Status init(std::span<can::Port* const> ports,
                            const JointDrivesConfig& cfg) noexcept;
  // One port: every bus index of `cfg` must be 0 (see single_bus()).
  [[nodiscard]] Status init(can::Port& port, const JointDrivesConfig& cfg) noexcept;
  // Starts the configuration (from kInitialized, kInactive or kError). kBadCommand in
  // other states.
  [[nodiscard]] Status configure(std::uint64_t now_ns) noexcept;
  // From kInactive. kBadCommand otherwise.
  [[nodiscard]] Status activate(std::uint64_t now_ns) noexcept;
  // From kActive / kActivating / kError (if configured). kBadCommand otherwise.
  [[nodiscard]] Status deactivate(std::uint64_t now_ns) noexcept;
  // Receives everything pending on the ports, updates feedback, advances the phase,
  // checks heartbeats and timeouts. kOk, or the status of a failed send.
  [[nodiscard]] Status read(std::uint64_t now_ns, JointFeedback& out) noexcept;
  // Sends the RPDOs (controlword + target torque) and the SYNC when the drives are
  // operational (one SYNC per port). Torque is applied only in kActive (else 0), rounded to the
  // nearest step of the torque object (per mille of the rated torque, or 0.1 mN m). A non-finite
  // torque sends 0 for that joint and returns kNonFinite; a torque beyond the object's data type
  // (INTEGER16 per mille, INTEGER32 0.1 mN m) is saturated and returns kClamped (the others
  // are still sent). The drive limits further, to its max torque 0x6072.
  [[nodiscard]] Status write(std::uint64_t now_ns,
                             const std::array<double, kJointCount>& torque_nm) noexcept;

  [[nodiscard]] DrivesState state() const noexcept { return state_; }
  [[nodiscard]] DrivesError error() const noexcept { return error_; }
  [[nodiscard]] std::size_t error_joint() const noexcept { return error_joint_; }
  // The configuration init() accepted (node-IDs and buses for the messages).
  [[nodiscard]] const JointDrivesConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] std::uint32_t abort_code() const noexcept { return abort_code_; }
  // Valid after a configuration error (see ConfigFailure); zero otherwise.
  [[nodiscard]] const ConfigFailure& config_failure() const noexcept { return failure_; }
  [[nodiscard]] const cia301::EmcyConsumer& emcy() const noexcept { return emcy_; }
  [[nodiscard]] std::size_t config_steps_done() const noexcept { return step_; }
  [[nodiscard]] std::size_t config_steps_total() const noexcept { return step_count_; }
  [[nodiscard]] const FacadeCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] std::size_t bus_count() const noexcept { return port_count_; }

 private:
  // One SDO transfer of the configuration: a download, or an upload whose value must
  // match `expect` under `expect_mask`.
  struct Step {
    std::uint8_t slot{0};  // joint index, or kSensorSlot
    bool upload{false};
    cia301::SdoWrite write{};
    std::uint32_t expect{0};
    std::uint32_t expect_mask{0};
  };
  // Per drive: 0x1000, 0x6060, three PDO sequences (RPDO1, TPDO1, TPDO2), 0x1017;
  // the sensor: 0x1000, two PDO sequences, 0x1017.
  static constexpr std::size_t kStepsPerDrive = 3 + 3 * cia301::kMaxPdoConfigSteps;
  static constexpr std::size_t kMaxSteps = (kJointCount + 1) * kStepsPerDrive;
  static constexpr std::size_t kSlots = kJointCount + 1;

  // Inline: 8 frames per cycle go through it.
  [[nodiscard]] Status send(std::size_t bus, const can::Frame& f) noexcept {
    const Status s = ports_[bus]->send(f);
    if (s != Status::kOk) fail(DrivesError::kPortError, 0);
    return s;
  }
  [[nodiscard]] Status send_nmt(cia301::NmtCommand c) noexcept;
  [[nodiscard]] Status build_steps() noexcept;
  [[nodiscard]] Status add_pdo_steps(std::uint8_t slot, const cia301::PdoConfig& p) noexcept;
  [[nodiscard]] Status advance_configuration(std::uint64_t now_ns) noexcept;
  void fail(DrivesError e, std::size_t joint) noexcept;
  void fail_step(DrivesError e, std::uint32_t value) noexcept;  // the current step failed
  void handle(std::size_t bus, const can::Frame& f, std::uint64_t now_ns, cia301::PdoFormat format,
              JointFeedback& out) noexcept;
  void handle_other(std::uint8_t route, const can::Frame& f, std::uint64_t now_ns,
                    JointFeedback& out) noexcept;
  void handle_sdo(const can::Frame& f) noexcept;
  [[nodiscard]] bool has_sensor() const noexcept { return cfg_.sensor.node != 0; }
  [[nodiscard]] std::uint8_t slot_node(std::size_t slot) const noexcept {
    return slot < kJointCount ? cfg_.node[slot] : cfg_.sensor.node;
  }
  [[nodiscard]] std::size_t slot_bus(std::size_t slot) const noexcept {
    return slot < kJointCount ? cfg_.bus[slot] : cfg_.sensor.bus;
  }
  void build_routes() noexcept;

  std::array<can::Port*, kMaxBuses> ports_{};
  std::size_t port_count_{0};
  JointDrivesConfig cfg_{};
  DrivesState state_{DrivesState::kUnconfigured};
  DrivesError error_{DrivesError::kNone};
  std::size_t error_joint_{0};
  std::uint32_t abort_code_{0};
  ConfigFailure failure_{};
  bool configured_{false};  // the configuration has completed once

  std::array<Step, kMaxSteps> steps_{};
  std::size_t step_count_{0};
  std::size_t step_{0};

  cia301::SdoClient sdo_{};
  cia301::HeartbeatConsumer heartbeat_{};
  cia301::EmcyConsumer emcy_{};
  std::array<cia301::SyncProducer, kMaxBuses> sync_{};
  // The drives' mappings of each torque object, [0] per mille, [1] fine (a drive uses
  // the one of torque_object_of(cfg_, j)).
  std::array<cia301::PdoMapping, 2> rpdo1_{}, tpdo1_{}, tpdo2_{};
  cia301::PdoMapping sensor_tpdo1_{}, sensor_tpdo2_{};
  // The same mappings as the cyclic path encodes and decodes them (set by init()).
  std::array<cia301::PdoLayout, 2> rpdo1_layout_{}, tpdo1_layout_{}, tpdo2_layout_{};
  cia301::PdoLayout sensor_tpdo1_layout_{}, sensor_tpdo2_layout_{};
  // Each drive's TPDO1 / TPDO2 layout (of its torque object) at joint + 8 x (TPDO - 1),
  // the low 4 bits of its route_ byte: handle() picks it with one index (set by init()).
  std::array<cia301::PdoLayout, 2 * (kJointCount + 1)> joint_rx_layout_{};
  // Per drive: torque_object_of(cfg_, j) == kTargetTorqueFine (the index into the above).
  std::array<bool, kJointCount> torque_fine_{};
  std::array<std::uint16_t, kJointCount> statusword_{};
  // decode_statusword(statusword_[j]), kept with statusword_ (decoded when it changes).
  std::array<cia402::DriveState, kJointCount> drive_state_{};
  // Per slot, its entry in heartbeat_ (HeartbeatConsumer::index_of, set by init()).
  std::array<std::size_t, kSlots> heartbeat_index_{};
  std::array<std::uint16_t, kJointCount> controlword_{};
  // Per slot, bits of the TPDOs received since the last SYNC on its bus: bit 0 TPDO1, bit 1 TPDO2.
  std::array<std::uint8_t, kSlots> tpdo_seen_{};
  std::array<std::uint8_t, cia301::kMaxNodeId + 1> slot_of_node_{};  // node-ID -> slot (0xFF none)
  // Per bus and 11-bit COB-ID (CiA 301 §7.3.3 pre-defined connection set: function code |
  // node-ID), what handle() does with a frame of that id received on that bus: the slot of
  // its node (bits 0-2) and the kind of its function code (bits 3-5, RouteKind in
  // joint_drives.cpp); 0xFE: one of our nodes, but it is on the other bus; 0xFF: no node of
  // ours. Set by init() from slot_of_node_: one load and one compare per frame pass a
  // drive's TPDO (instead of the split, the node lookup, the function's comparisons and
  // the bus check).
  std::array<std::array<std::uint8_t, can::kMaxStandardId + 1>, kMaxBuses> route_{};
  std::array<std::uint8_t, kSlots> bus_of_slot_{};  // slot_bus(), set by init()
  // Per bus: 0xFF in the bytes of its slots, as tpdo_seen_ read as one word (set by init();
  // write() clears a bus's slots with one mask). kSlots == 8: one 64-bit word.
  std::array<std::uint64_t, kMaxBuses> slots_of_bus_{};
  JointFeedback fb_{};                  // the latest values; a stale joint keeps its last ones
  std::uint64_t started_ns_{0};         // NMT start sent
  std::array<bool, kSlots> started_{};  // a heartbeat after the start said operational
  // The last heartbeat scan of read() (running) found every slot started and none lost,
  // and nothing it reads has changed since: no heartbeat frame reached the consumer, its
  // check() timed nobody out, no new NMT start. The scan would give the same answer, so
  // read() skips it (started nodes make it independent of the time).
  bool heartbeat_settled_{false};
  std::uint64_t phase_deadline_ns_{0};
  FacadeCounters counters_{};
  // One cycle's frames of a bus in one poll (single bus: 16 TPDOs, 2 of the sensor and
  // every 20th cycle 8 heartbeats).
  std::array<can::Frame, 32> rx_{};
};

}  // namespace lwrctl::hal
