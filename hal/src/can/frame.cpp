#include "lwrctl/hal/can/frame.hpp"

#include <array>

#include "lwrctl/hal/can/port.hpp"

namespace lwrctl::hal::can {

namespace {
// ISO 11898-1:2015 Table 5 (CAN FD): DLC -> data length. DLC 0..8 are the lengths.
constexpr std::array<std::uint8_t, 16> kFdDlcLength = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
}  // namespace

bool same_content(const Frame& a, const Frame& b) noexcept {
  if (a.id != b.id || a.flags != b.flags || a.len != b.len) return false;
  if (a.rtr()) return true;
  const std::size_t n = a.len <= kMaxFdLength ? a.len : kMaxFdLength;
  for (std::size_t i = 0; i < n; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

bool is_valid_fd_length(std::size_t len) noexcept { return length_to_dlc(len) != 0xFF; }

std::uint8_t length_to_dlc(std::size_t len) noexcept {
  for (std::size_t dlc = 0; dlc < kFdDlcLength.size(); ++dlc) {
    if (kFdDlcLength[dlc] == len) return static_cast<std::uint8_t>(dlc);
  }
  return 0xFF;
}

std::size_t dlc_to_length(std::uint8_t dlc, bool fd) noexcept {
  if (dlc > 15) return 0;
  if (!fd) return dlc > 8 ? 8 : dlc;
  return kFdDlcLength[dlc];
}

namespace {
Status build(std::uint32_t id, std::span<const std::uint8_t> bytes, std::uint8_t flags, Frame& out) noexcept {
  out = Frame{};
  out.id = id;
  out.flags = flags;
  const std::size_t max = (flags & flag::kFd) != 0 ? kMaxFdLength : kMaxClassicLength;
  if (bytes.size() > max) return Status::kInvalidFrame;
  out.len = static_cast<std::uint8_t>(bytes.size());
  for (std::size_t i = 0; i < bytes.size(); ++i) out.data[i] = bytes[i];
  const Status s = validate(out);
  if (s != Status::kOk) out.len = 0;
  return s;
}
}  // namespace

Status make_classic(std::uint32_t id, std::span<const std::uint8_t> bytes, Frame& out, bool extended) noexcept {
  return build(id, bytes, extended ? flag::kExtended : std::uint8_t{0}, out);
}

Status make_fd(std::uint32_t id, std::span<const std::uint8_t> bytes, Frame& out, bool brs, bool extended) noexcept {
  const auto flags = static_cast<std::uint8_t>(flag::kFd | (brs ? flag::kBrs : 0) | (extended ? flag::kExtended : 0));
  return build(id, bytes, flags, out);
}

Status make_remote(std::uint32_t id, std::uint8_t requested_len, Frame& out, bool extended) noexcept {
  out = Frame{};
  out.id = id;
  out.flags = static_cast<std::uint8_t>(flag::kRtr | (extended ? flag::kExtended : 0));
  out.len = requested_len;
  const Status s = validate(out);
  if (s != Status::kOk) out.len = 0;
  return s;
}

bool filter_matches(const Filter& f, const Frame& frame) noexcept {
  return frame.extended() == f.extended && (frame.id & f.mask) == (f.id & f.mask);
}

}  // namespace lwrctl::hal::can
