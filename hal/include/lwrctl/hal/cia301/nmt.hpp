#pragma once
// CiA 301 v4.2.0 §7.2.8: network management. Master side: module control commands
// (§7.2.8.3.1, COB-ID 0x000, 2 bytes: command specifier, node-ID or 0 = all nodes);
// error control: boot-up and heartbeat (§7.2.8.3.2, COB-ID 0x700 + node, 1 byte state),
// and the heartbeat consumer (§7.2.8.3.2.2, object 0x1016) with time as input.
#include <array>
#include <cstddef>
#include <cstdint>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::cia301 {

// Command specifiers, CiA 301 §7.2.8.3.1 (Figures 45-49).
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
[[nodiscard]] bool is_nmt_command(std::uint8_t cs) noexcept;

// node 0 = every node (broadcast), else 1..127.
[[nodiscard]] Status encode_nmt(NmtCommand cmd, std::uint8_t node, can::Frame& out) noexcept;
// Slave side (emulated drive): kWrongCobId (not 0x000 / extended / RTR), kTooShort /
// kTooLong (not 2 bytes), kBadCommand, kInvalidArgument (node byte > 127).
[[nodiscard]] Status decode_nmt(const can::Frame& f, NmtCommand& cmd, std::uint8_t& node) noexcept;

// NMT states as sent in the heartbeat byte (§7.2.8.3.2.1, Figure 62; bit 7 is the node
// guarding toggle bit and is 0 in heartbeats).
enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};
[[nodiscard]] bool is_nmt_state(std::uint8_t b) noexcept;
[[nodiscard]] const char* to_string(NmtState s) noexcept;

[[nodiscard]] Status encode_heartbeat(std::uint8_t node, NmtState state, can::Frame& out) noexcept;
// kWrongCobId (not 0x701..0x77F, extended, RTR), kTooShort/kTooLong (not 1 byte),
// kBadValue (state byte not one of NmtState).
[[nodiscard]] Status decode_heartbeat(const can::Frame& f, std::uint8_t& node, NmtState& state) noexcept;

// Heartbeat consumer (object 0x1016: up to 127 entries of node + consumer time; here
// a fixed number of slots). Monitoring of a node starts with its first heartbeat
// (§7.2.8.3.2.2: "the heartbeat consumer starts with the reception of the first
// heartbeat"); a timeout of 0 disables the slot.
inline constexpr std::size_t kMaxHeartbeatNodes = 8;

enum class HeartbeatStatus : std::uint8_t { kUnconfigured, kWaiting, kAlive, kTimedOut };

struct HeartbeatEntry {
  std::uint8_t node{0};
  std::uint64_t timeout_ns{0};
  std::uint64_t last_ns{0};
  NmtState state{NmtState::kBootUp};
  HeartbeatStatus status{HeartbeatStatus::kUnconfigured};
  std::uint32_t boot_ups{0};   // boot-up messages: the node was reset (§7.2.8.3.2.3)
  std::uint32_t timeouts{0};
};

class HeartbeatConsumer {
 public:
  // kInvalidArgument for a bad node, kNoSpace when all slots are used. Re-configuring
  // a node replaces its timeout and restarts its monitoring.
  [[nodiscard]] Status configure(std::uint8_t node, std::uint64_t timeout_ns) noexcept;
  // kOk when it was a heartbeat of a monitored node (consumed); kWrongCobId when the
  // frame is not a heartbeat or its node is not monitored; otherwise the error of
  // decode_heartbeat (counted in rejected()).
  [[nodiscard]] Status on_frame(const can::Frame& f, std::uint64_t now_ns) noexcept;
  // Checks the deadlines; returns how many nodes timed out with this call (each timeout
  // is reported once, until the node is heard again).
  std::size_t check(std::uint64_t now_ns) noexcept;
  // The slot of a node, or nullptr.
  [[nodiscard]] const HeartbeatEntry* find(std::uint8_t node) const noexcept;
  // The index of a node's slot (stable until the consumer is reset; configure() only
  // appends), or kMaxHeartbeatNodes; at(index_of(node)) == find(node).
  [[nodiscard]] std::size_t index_of(std::uint8_t node) const noexcept;
  [[nodiscard]] const HeartbeatEntry* at(std::size_t index) const noexcept {
    return index < count_ ? &entries_[index] : nullptr;
  }
  [[nodiscard]] std::uint32_t rejected() const noexcept { return rejected_; }

 private:
  std::array<HeartbeatEntry, kMaxHeartbeatNodes> entries_{};
  std::size_t count_{0};
  // The earliest last_ns + timeout_ns of the alive entries (saturated; UINT64_MAX when
  // none is alive), valid while no heartbeat and no configure() came since check()
  // computed it: until then no entry can time out at or before it, so check() returns 0
  // without the scan (it runs in every control cycle, a heartbeat comes every 20th).
  std::uint64_t next_deadline_{0};
  bool deadline_valid_{false};
  std::uint32_t rejected_{0};  // heartbeat-COB frames that did not decode
};

}  // namespace lwrctl::hal::cia301
