#pragma once
// candump log format (can-utils `candump -l` / `log2asc` input; lib.c sprint_canframe):
//   (1700000000.123456) vcan0 123#DEADBEEF        classic, 3 hex digits for 11-bit ids
//   (1700000000.123456) vcan0 12345678#00         29-bit ids: 8 hex digits
//   (1700000000.123456) vcan0 123#R               remote frame; "123#R8" with a DLC
//   (1700000000.123456) vcan0 123##1AABB          FD: "##", flags nibble (BRS 1, ESI 2), data
// Data in upper-case hex without separators. The writer formats into a caller-supplied
// buffer (no I/O, no allocation, no snprintf); the parser reads one line.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::can {

// Longest line: "(" 20-digit seconds "." 6 ")" " " iface " " 8 "##" 1 + 128 + '\n'.
inline constexpr std::size_t kMaxInterfaceName = 15;  // IFNAMSIZ - 1 in Linux
inline constexpr std::size_t kCandumpLineMax = 1 + 20 + 1 + 6 + 1 + 1 + kMaxInterfaceName + 1 + 8 + 2 + 1 + 128 + 1;

// Writes one line (with '\n', without a terminating NUL) for `frame`, timestamp from
// frame.timestamp_ns. `written` = characters written. kNoSpace when `out` is too
// small (nothing useful written), kInvalidFrame / kInvalidArgument for a frame that does
// not validate or an empty / too long / blank-containing interface name.
[[nodiscard]] Status format_candump(const Frame& frame, std::string_view iface, std::span<char> out,
                                    std::size_t& written) noexcept;

// Parses one line (a trailing '\n' or "\r\n" is allowed). kParseError for anything not
// in the format above, kInvalidFrame for a well-formed line with an invalid frame
// (e.g. FD length 9). `iface` views into `line`.
[[nodiscard]] Status parse_candump(std::string_view line, Frame& frame, std::string_view& iface) noexcept;

}  // namespace lwrctl::hal::can
