#pragma once
// Strict emulated CANopen node (CiA 301 v4.2 slave side) on a lwrctl::hal CAN port:
// NMT state machine with boot-up, expedited SDO server with the abort codes of Table 22,
// PDO communication / mapping parameters changeable only in pre-operational and only by
// the standard sequence (§7.5.2.35-38), synchronous RPDOs applied at the next SYNC,
// TPDOs sent at SYNC (type 0 only when their data changed), heartbeat producer (0x1017,
// time-driven by tick()), EMCY producer.
// The dictionary is the EDS's (CiA 306, dictionary_from_eds): which objects exist, their
// data types, access, limits, PDO-mappability and defaults; the rules above are this
// class's behaviour. Host library: the dictionary is built on the heap at construction,
// never per cycle. Documented object by object in docs/hal.md (kept equal to
// dictionary() by a test).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "lwrctl/emulated/eds.hpp"
#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/can/port.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"

namespace lwrctl::emulated {

namespace can = lwrctl::hal::can;
namespace cia301 = lwrctl::hal::cia301;

enum class DataType : std::uint8_t { kU8, kI8, kU16, kI16, kU32, kI32 };
enum class Access : std::uint8_t { kConst, kRo, kWo, kRw };
[[nodiscard]] std::size_t byte_size(DataType t) noexcept;
[[nodiscard]] const char* to_string(DataType t) noexcept;  // "UNSIGNED16", ... (CiA 301 names)
[[nodiscard]] const char* to_string(Access a) noexcept;    // "const", "ro", "wo", "rw"

struct ObjectDef {
  std::uint16_t index{0};
  std::uint8_t sub{0};
  DataType type{DataType::kU8};
  Access access{Access::kRo};
  bool mappable{false};
  std::int64_t min{0};
  std::int64_t max{0};
  std::int64_t default_value{0};
  std::string name;
};

struct Object {
  ObjectDef def{};
  std::int64_t value{0};
};

// The dictionary an EDS describes (eds.hpp) for node `node_id`, sorted by index and
// sub-index: one ObjectDef per VAR / sub-index; $NODEID resolved; limits LowLimit /
// HighLimit, else the data type's range; rw, rwr and rww are Access::kRw (the mapping
// direction checks read the access only as "writable" / "readable", CiA 301 §7.4.8).
// Throws eds::Error naming the section and line of an entry the node cannot hold (a data
// type other than (UN)SIGNED8/16/32, no DefaultValue, a limit outside the other).
[[nodiscard]] std::vector<ObjectDef> dictionary_from_eds(const eds::File& f, std::uint8_t node_id);
// The EDS at `path`, or with an empty path the committed one of that name
// (firmware/boards/linux/config/<committed>). Throws eds::Error.
[[nodiscard]] eds::File load_node_eds(const std::string& path, const char* committed);

// One PDO frame that goes on the bus every cycle (for the bus budget).
struct CycleFrame {
  std::uint32_t id{0};
  std::size_t bytes{0};
  bool from_master{false};  // RPDO (sent by the master) or SYNC
};

class Node {
 public:
  // The dictionary of `eds` for `node_id`; its PDOs are the communication / mapping pairs
  // 0x1400+k / 0x1600+k (RPDO k+1) and 0x1800+k / 0x1A00+k (TPDO k+1), each with sub 1
  // (COB-ID), sub 2 (transmission type) and mapping subs 0..8. Throws eds::Error for an
  // EDS this node cannot hold and std::invalid_argument for a missing object it needs.
  Node(can::Port& port, std::uint8_t node_id, const eds::File& eds);
  virtual ~Node() = default;
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  // Power on (or power cycle): initialising -> every object to its default -> boot-up
  // message (0x700 + node, 0x00) -> pre-operational.
  void power_on(std::uint64_t now_ns) noexcept;
  // Power off: the node neither receives nor sends (heartbeat stops); outputs go to zero.
  void power_off() noexcept;
  [[nodiscard]] bool powered() const noexcept { return powered_; }

  // Dedicated port: receive everything pending and run the node's timers.
  void step(std::uint64_t now_ns) noexcept;
  // Shared port (NodeRack): one received frame, then tick() once per step.
  void on_frame(const can::Frame& f, std::uint64_t now_ns) noexcept;
  // The node's time-driven part: the heartbeat producer (0x1017) and the device's own
  // progress (on_tick: the CiA 402 automatic transitions). Call it periodically, also
  // when no frame arrives (a heartbeat is due on a quiet bus too); its resolution is
  // the period of the calls. Time is the caller's (only programs own clocks).
  void tick(std::uint64_t now_ns) noexcept;

  [[nodiscard]] std::uint8_t node_id() const noexcept { return node_; }
  [[nodiscard]] cia301::NmtState nmt() const noexcept { return nmt_; }
  [[nodiscard]] const std::vector<Object>& dictionary() const noexcept { return od_; }
  [[nodiscard]] const Object* find(std::uint16_t index, std::uint8_t sub) const noexcept;
  [[nodiscard]] std::int64_t value(std::uint16_t index,
                                   std::uint8_t sub) const noexcept;  // 0 if absent
  // The frames this node's valid PDOs put on the bus each SYNC (TPDOs and RPDOs with a
  // synchronous transmission type; RPDOs are counted as sent by the master every cycle).
  void cycle_frames(std::vector<CycleFrame>& out) const;

  [[nodiscard]] std::uint32_t emcy_sent() const noexcept { return emcy_sent_; }
  [[nodiscard]] std::uint32_t sdo_aborts_sent() const noexcept { return aborts_sent_; }
  [[nodiscard]] std::uint32_t syncs_seen() const noexcept { return syncs_; }
  [[nodiscard]] std::uint32_t pdo_length_errors() const noexcept { return pdo_length_errors_; }
  // The frame format of this node's PDOs and the SYNC it takes (the node's CAN FD
  // setting, a device parameter like its bit rate): classic by default; kFdBrs on a CAN
  // FD bus. SDO, NMT, heartbeat and EMCY are classic frames in both.
  void set_pdo_format(cia301::PdoFormat f) noexcept { pdo_format_ = f; }
  [[nodiscard]] cia301::PdoFormat pdo_format() const noexcept { return pdo_format_; }
  // Frames addressed to this node in the wrong format (FD where classic is configured
  // or the reverse): not processed, as a controller in the other mode would not.
  [[nodiscard]] std::uint32_t format_errors() const noexcept { return format_errors_; }

 protected:
  // The derived device's check that the EDS has an object its behaviour uses, with that
  // data type: std::invalid_argument naming the EDS file and the object otherwise.
  void require(std::uint16_t index, std::uint8_t sub, DataType type) const;
  // The concrete device's parameter over the EDS's DefaultValue (as a DCF sets it, CiA
  // 306 §11): within the entry's limits, else std::invalid_argument.
  void set_default(std::uint16_t index, std::uint8_t sub, std::int64_t v);
  [[nodiscard]] const std::string& eds_path() const noexcept { return eds_path_; }
  Object* find_mut(std::uint16_t index, std::uint8_t sub) noexcept;
  void set_value(std::uint16_t index, std::uint8_t sub, std::int64_t v) noexcept;
  // EMCY (only in pre-operational and operational). code 0 = error reset.
  void send_emcy(std::uint16_t code, std::uint8_t error_register) noexcept;
  [[nodiscard]] Object* object_by_index(std::size_t i) noexcept { return &od_[i]; }
  // Whether the enabled mapping (entries 1..sub 0) of an RPDO other than RPDO
  // `except_number` holds (index, sub), whether or not that RPDO is valid.
  [[nodiscard]] bool rpdo_maps(std::uint16_t index, std::uint8_t sub,
                               std::uint16_t except_number = 0) const noexcept;

  // Device hooks.
  // SDO download after the generic checks (existence, access, length, range): 0 to
  // accept, or an abort code (device state, invalid value).
  [[nodiscard]] virtual std::uint32_t check_device_write(const Object& o, std::int64_t v) noexcept;
  // A mapping about to be enabled (sub 0 = n, after the generic checks: objects exist,
  // n <= 8, at most 64 bits) with its n entries: 0 to accept, or an abort code.
  [[nodiscard]] virtual std::uint32_t check_mapping(
      bool rpdo, std::uint16_t number, std::span<const cia301::PdoEntry> entries) noexcept;
  // An object was written (by SDO or by an RPDO).
  virtual void on_written(Object& o) noexcept;
  // SYNC in operational: sample the inputs (before the TPDOs go out) ...
  virtual void on_sync_sample(std::uint64_t now_ns) noexcept = 0;
  // ... and act on the RPDO data received since the previous SYNC (after it was written).
  virtual void on_sync_apply(std::uint64_t now_ns) noexcept = 0;
  // Every tick() while powered, in every NMT state: what the device does with time.
  virtual void on_tick(std::uint64_t now_ns) noexcept;
  // NMT state change (after the change); resets call on_reset_application first.
  virtual void on_nmt(cia301::NmtState from, cia301::NmtState to) noexcept;
  // Reset node: the application (0x2000-0x9FFF) back to defaults; outputs off.
  virtual void on_reset_application() noexcept;
  virtual void on_power_off() noexcept;

  can::Port* port_;

 private:
  struct Pdo {
    bool rpdo{false};
    std::uint16_t number{0};
    std::size_t cob{0}, type{0}, count{0};  // indices into od_
    std::array<std::size_t, 8> entry{};     // od_ index of mapping sub 1..8
    std::array<std::size_t, 8> mapped{};    // od_ index of the mapped objects (compiled)
    std::array<std::uint8_t, 8> bits{};
    std::size_t mapped_count{0};
    std::size_t bytes{0};
    bool pending{false};
    std::array<std::uint64_t, 8> pending_values{};
    bool sent{false};                    // TPDO: sent since its parameters / NMT operational
    std::array<std::uint8_t, 8> last{};  // TPDO: the data it sent last (type 0 events)
  };

  void send(const can::Frame& f) noexcept;
  void reset_communication(std::uint64_t now_ns) noexcept;
  void set_nmt(cia301::NmtState s) noexcept;
  void handle_nmt(const can::Frame& f, std::uint64_t now_ns) noexcept;
  void handle_sdo(const can::Frame& f, std::uint64_t now_ns) noexcept;
  void handle_sync(const can::Frame& f, std::uint64_t now_ns) noexcept;
  void handle_rpdo(Pdo& p, const can::Frame& f) noexcept;
  void abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) noexcept;
  [[nodiscard]] std::uint32_t check_pdo_write(const Object& o, std::int64_t v) noexcept;
  void compile(Pdo& p) noexcept;
  void write_mapped(Pdo& p, std::span<const std::uint64_t> raw) noexcept;
  [[nodiscard]] Pdo* pdo_of(std::uint16_t index) noexcept;
  [[nodiscard]] bool pdo_valid(const Pdo& p) const noexcept;

  void add_pdo(bool rpdo, std::uint16_t number);
  void finish_dictionary();

  std::uint8_t node_;
  std::string eds_path_;
  std::vector<Object> od_;
  std::vector<Pdo> pdos_;
  bool finished_{false};
  bool powered_{false};
  cia301::NmtState nmt_{cia301::NmtState::kBootUp};
  std::uint64_t next_heartbeat_ns_{0};
  std::uint8_t sync_count_{0};
  std::uint32_t emcy_sent_{0};
  std::uint32_t aborts_sent_{0};
  std::uint32_t syncs_{0};
  std::uint32_t pdo_length_errors_{0};
  std::uint32_t format_errors_{0};
  cia301::PdoFormat pdo_format_{cia301::PdoFormat::kClassic};
  std::array<can::Frame, 16> rx_{};
};

// Several nodes on one port (the in-process bus has 8 ports: master + 7 drives + sensor
// need 9). Nodes of a rack do not hear each other, which these nodes never need.
class NodeRack {
 public:
  explicit NodeRack(can::Port& port) : port_(&port) {}
  void add(Node& n) { nodes_.push_back(&n); }
  void step(std::uint64_t now_ns) noexcept;

 private:
  can::Port* port_;
  std::vector<Node*> nodes_;
  std::array<can::Frame, 32> rx_{};
};

// Object indices of the communication area used by both nodes.
namespace od {
inline constexpr std::uint16_t kDeviceType = 0x1000;
inline constexpr std::uint16_t kErrorRegister = 0x1001;
inline constexpr std::uint16_t kCobIdSync = 0x1005;
inline constexpr std::uint16_t kStoreParameters = 0x1010;
inline constexpr std::uint16_t kCobIdEmcy = 0x1014;
inline constexpr std::uint16_t kProducerHeartbeat = 0x1017;
inline constexpr std::uint16_t kIdentity = 0x1018;
inline constexpr std::uint32_t kSaveSignature = 0x65766173;  // "save", CiA 301 §7.5.2.13
}  // namespace od

}  // namespace lwrctl::emulated
