#pragma once
// CiA 301 v4.2.0 §7.3.3, Table 77 (pre-defined connection set): 11-bit COB-ID =
// function code (bits 10-7) | node-ID (bits 6-0). Node-IDs 1..127 (§7.2.7; 0 only as
// the NMT broadcast address).
#include <cstdint>

namespace lwrctl::hal::cia301 {

inline constexpr std::uint8_t kMinNodeId = 1;
inline constexpr std::uint8_t kMaxNodeId = 127;
inline constexpr std::uint8_t kNodeIdMask = 0x7F;

namespace cob {
inline constexpr std::uint32_t kNmt = 0x000;        // NMT module control (§7.2.8.3.1)
inline constexpr std::uint32_t kSync = 0x080;       // SYNC (§7.2.5)
inline constexpr std::uint32_t kEmcyBase = 0x080;   // EMCY = 0x080 + node (§7.2.7)
inline constexpr std::uint32_t kTpdo1Base = 0x180;  // TPDO1..4 = 0x180/0x280/0x380/0x480 + node
inline constexpr std::uint32_t kRpdo1Base = 0x200;  // RPDO1..4 = 0x200/0x300/0x400/0x500 + node
inline constexpr std::uint32_t kSdoTxBase = 0x580;  // SDO server -> client (responses)
inline constexpr std::uint32_t kSdoRxBase = 0x600;  // SDO client -> server (requests)
inline constexpr std::uint32_t kHeartbeatBase = 0x700;  // NMT error control (§7.2.8.3.2)
inline constexpr std::uint32_t kPdoStep = 0x100;    // distance between PDO1..4 COB-IDs
}  // namespace cob

[[nodiscard]] constexpr bool is_valid_node_id(std::uint32_t node) noexcept {
  return node >= kMinNodeId && node <= kMaxNodeId;
}

}  // namespace lwrctl::hal::cia301
