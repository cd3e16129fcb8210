#pragma once
// One CAN frame, classic (ISO 11898-1 CAN 2.0A/B) or CAN FD, in a fixed-size value
// type. Layout follows the information content of Linux's struct canfd_frame (the
// SocketCAN port will copy field by field), plus the receive timestamp.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::can {

inline constexpr std::uint32_t kMaxStandardId = 0x7FFu;       // 11-bit identifier
inline constexpr std::uint32_t kMaxExtendedId = 0x1FFFFFFFu;  // 29-bit identifier
inline constexpr std::size_t kMaxClassicLength = 8;
inline constexpr std::size_t kMaxFdLength = 64;

// Frame flags (bit patterns). kBrs / kEsi have the values of the candump "##<flags>"
// nibble (CANFD_BRS = 0x01, CANFD_ESI = 0x02 in linux/can.h), so the log writer can
// emit the nibble directly.
namespace flag {
inline constexpr std::uint8_t kBrs = 0x01;       // FD: bit rate switch in the data phase
inline constexpr std::uint8_t kEsi = 0x02;       // FD: error state indicator (sender error passive)
inline constexpr std::uint8_t kFd = 0x04;        // FD frame format (FDF); CANFD_FDF in linux/can.h
inline constexpr std::uint8_t kExtended = 0x10;  // 29-bit identifier (IDE)
inline constexpr std::uint8_t kRtr = 0x20;       // remote transmission request (classic only)
inline constexpr std::uint8_t kFdNibbleMask = kBrs | kEsi | kFd;
inline constexpr std::uint8_t kAll = kBrs | kEsi | kFd | kExtended | kRtr;
}  // namespace flag

struct Frame {
  std::uint32_t id{0};         // 11 or 29 bits, no flag bits mixed in
  std::uint8_t len{0};         // data length in bytes (for RTR: the requested length)
  std::uint8_t flags{0};       // flag::*
  std::array<std::uint8_t, kMaxFdLength> data{};
  std::uint64_t timestamp_ns{0};  // receive time, set by the port (input, not a clock read)

  [[nodiscard]] constexpr bool extended() const noexcept { return (flags & flag::kExtended) != 0; }
  [[nodiscard]] constexpr bool fd() const noexcept { return (flags & flag::kFd) != 0; }
  [[nodiscard]] constexpr bool rtr() const noexcept { return (flags & flag::kRtr) != 0; }
  [[nodiscard]] constexpr bool brs() const noexcept { return (flags & flag::kBrs) != 0; }
  [[nodiscard]] std::span<const std::uint8_t> payload() const noexcept {
    return {data.data(), rtr() ? std::size_t{0} : std::size_t{len} <= kMaxFdLength ? len : kMaxFdLength};
  }
};

// Equality of the transmitted content: id, flags, length and the first `len` data
// bytes (bytes past len and the timestamp do not go on the bus).
[[nodiscard]] bool same_content(const Frame& a, const Frame& b) noexcept;

// CAN FD allows only these payload lengths (ISO 11898-1:2015, DLC 9..15 ->
// 12,16,20,24,32,48,64).
[[nodiscard]] bool is_valid_fd_length(std::size_t len) noexcept;
// DLC code of a length (0..15), for a valid classic or FD length; 0xFF otherwise.
[[nodiscard]] std::uint8_t length_to_dlc(std::size_t len) noexcept;
// Length of a DLC code; classic frames treat DLC 9..15 as 8 bytes (ISO 11898-1).
[[nodiscard]] std::size_t dlc_to_length(std::uint8_t dlc, bool fd) noexcept;

// kOk, or kInvalidFrame: id beyond 11/29 bits, unknown flag bits, classic length > 8,
// FD length not in the FD set, RTR on an FD frame, BRS/ESI on a classic frame.
// Inline: every frame sent through a port is validated.
[[nodiscard]] inline Status validate(const Frame& f) noexcept {
  // First the frame every CANopen message of the cyclic path is (classic data frame,
  // 11-bit id, no flags): what the checks below accept for flags 0, in three compares.
  if (f.flags == 0 && f.id <= kMaxStandardId && f.len <= kMaxClassicLength) return Status::kOk;
  if ((f.flags & static_cast<std::uint8_t>(~flag::kAll)) != 0) return Status::kInvalidFrame;
  if (f.id > (f.extended() ? kMaxExtendedId : kMaxStandardId)) return Status::kInvalidFrame;
  if (f.fd()) {
    if (f.rtr()) return Status::kInvalidFrame;  // FD frames have no remote form (RRS always 0)
    if (!is_valid_fd_length(f.len)) return Status::kInvalidFrame;
  } else {
    if ((f.flags & (flag::kBrs | flag::kEsi)) != 0) return Status::kInvalidFrame;  // FD-only bits
    if (f.len > kMaxClassicLength) return Status::kInvalidFrame;
  }
  return Status::kOk;
}

// Builders; they return kInvalidFrame (and leave `out` a zero-length frame with the id)
// when the result would not validate.
[[nodiscard]] Status make_classic(std::uint32_t id, std::span<const std::uint8_t> bytes, Frame& out,
                                  bool extended = false) noexcept;
[[nodiscard]] Status make_fd(std::uint32_t id, std::span<const std::uint8_t> bytes, Frame& out,
                             bool brs = false, bool extended = false) noexcept;
[[nodiscard]] Status make_remote(std::uint32_t id, std::uint8_t requested_len, Frame& out,
                                 bool extended = false) noexcept;

}  // namespace lwrctl::hal::can
