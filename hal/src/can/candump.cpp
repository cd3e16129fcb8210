#include "lwrctl/hal/can/candump.hpp"

namespace lwrctl::hal::can {

namespace {

constexpr char kHex[] = "0123456789ABCDEF";
constexpr std::uint64_t kNsPerS = 1000000000u;
constexpr std::uint64_t kNsPerUs = 1000u;

// Bounded writer: every put checks the space; `ok` stays false once anything overflowed.
struct Writer {
  std::span<char> out;
  std::size_t n{0};
  bool ok{true};
  void put(char c) noexcept {
    if (n < out.size()) {
      out[n++] = c;
    } else {
      ok = false;
    }
  }
  void hex(std::uint64_t v, int digits) noexcept {
    for (int d = digits - 1; d >= 0; --d) put(kHex[(v >> (4 * d)) & 0xFu]);
  }
  // Decimal, zero-padded to at least `width` digits (candump: %010llu.%06llu).
  void dec(std::uint64_t v, int width) noexcept {
    char tmp[20];
    int len = 0;
    do {
      tmp[len++] = static_cast<char>('0' + static_cast<int>(v % 10u));
      v /= 10u;
    } while (v != 0 && len < 20);
    for (int i = len; i < width; ++i) put('0');
    while (len > 0) put(tmp[--len]);
  }
};

int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

bool valid_iface(std::string_view iface) noexcept {
  if (iface.empty() || iface.size() > kMaxInterfaceName) return false;
  for (char c : iface) {
    if (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '(' || c == ')') return false;
  }
  return true;
}

}  // namespace

Status format_candump(const Frame& frame, std::string_view iface, std::span<char> out, std::size_t& written) noexcept {
  written = 0;
  if (validate(frame) != Status::kOk) return Status::kInvalidFrame;
  if (!valid_iface(iface)) return Status::kInvalidArgument;
  Writer w{out};
  w.put('(');
  w.dec(frame.timestamp_ns / kNsPerS, 10);
  w.put('.');
  w.dec((frame.timestamp_ns % kNsPerS) / kNsPerUs, 6);
  w.put(')');
  w.put(' ');
  for (char c : iface) w.put(c);
  w.put(' ');
  w.hex(frame.id, frame.extended() ? 8 : 3);
  w.put('#');
  if (frame.fd()) {
    w.put('#');
    w.put(kHex[frame.flags & (flag::kBrs | flag::kEsi)]);  // FDF is implied by "##"
  } else if (frame.rtr()) {
    w.put('R');
    if (frame.len > 0) w.put(kHex[frame.len & 0xFu]);  // can-utils prints a non-zero DLC
  }
  if (!frame.rtr()) {
    for (std::size_t i = 0; i < frame.len; ++i) w.hex(frame.data[i], 2);
  }
  w.put('\n');
  if (!w.ok) return Status::kNoSpace;
  written = w.n;
  return Status::kOk;
}

Status parse_candump(std::string_view line, Frame& frame, std::string_view& iface) noexcept {
  frame = Frame{};
  iface = {};
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  std::size_t i = 0;
  const auto at = [&](std::size_t k) noexcept { return k < line.size() ? line[k] : '\0'; };
  if (at(i++) != '(') return Status::kParseError;
  // seconds
  std::uint64_t sec = 0;
  std::size_t digits = 0;
  while (at(i) >= '0' && at(i) <= '9') {
    if (digits == 19) return Status::kParseError;  // would overflow the ns timestamp
    sec = sec * 10u + static_cast<std::uint64_t>(at(i) - '0');
    ++i;
    ++digits;
  }
  if (digits == 0 || at(i++) != '.') return Status::kParseError;
  std::uint64_t usec = 0;
  digits = 0;
  while (at(i) >= '0' && at(i) <= '9') {
    if (digits == 6) return Status::kParseError;
    usec = usec * 10u + static_cast<std::uint64_t>(at(i) - '0');
    ++i;
    ++digits;
  }
  if (digits != 6 || at(i++) != ')' || at(i++) != ' ') return Status::kParseError;
  if (sec > (UINT64_MAX - usec * kNsPerUs) / kNsPerS) return Status::kParseError;
  frame.timestamp_ns = sec * kNsPerS + usec * kNsPerUs;
  // interface
  const std::size_t iface_begin = i;
  while (i < line.size() && line[i] != ' ') ++i;
  // Not substr(): it may throw std::out_of_range, which the embedded build must not reference.
  iface = std::string_view(line.data() + iface_begin, i - iface_begin);
  if (!valid_iface(iface) || at(i++) != ' ') return Status::kParseError;
  // identifier: 3 hex digits = 11-bit, 8 = 29-bit (can-utils' rule)
  std::uint32_t id = 0;
  digits = 0;
  while (hex_value(at(i)) >= 0) {
    if (digits == 8) return Status::kParseError;
    id = (id << 4) | static_cast<std::uint32_t>(hex_value(at(i)));
    ++i;
    ++digits;
  }
  if (digits == 8) {
    frame.flags |= flag::kExtended;
  } else if (digits != 3) {
    return Status::kParseError;
  }
  frame.id = id;
  if (at(i++) != '#') return Status::kParseError;
  std::size_t max_len = kMaxClassicLength;
  if (at(i) == '#') {
    ++i;
    const int fl = hex_value(at(i++));
    if (fl < 0 || (fl & ~(flag::kBrs | flag::kEsi | flag::kFd)) != 0) return Status::kParseError;
    frame.flags = static_cast<std::uint8_t>(frame.flags | flag::kFd | (fl & (flag::kBrs | flag::kEsi)));
    max_len = kMaxFdLength;
  } else if (at(i) == 'R' || at(i) == 'r') {
    ++i;
    frame.flags |= flag::kRtr;
    if (i < line.size()) {
      const int dlc = hex_value(at(i++));
      if (dlc < 0 || dlc > 8 || i != line.size()) return Status::kParseError;
      frame.len = static_cast<std::uint8_t>(dlc);
    }
    return validate(frame);
  }
  std::size_t len = 0;
  while (i < line.size()) {
    const int hi = hex_value(at(i));
    const int lo = hex_value(at(i + 1));
    if (hi < 0 || lo < 0 || len == max_len) return Status::kParseError;
    frame.data[len++] = static_cast<std::uint8_t>((hi << 4) | lo);
    i += 2;
  }
  frame.len = static_cast<std::uint8_t>(len);
  return validate(frame);
}

}  // namespace lwrctl::hal::can
