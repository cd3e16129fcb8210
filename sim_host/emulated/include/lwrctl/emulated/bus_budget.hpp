#pragma once
// Bus budget of one control cycle (issue 9 §3): worst-case frame lengths of classic
// CAN and CAN FD (11-bit identifiers), summed over the frames of a cycle as the
// nodes' actual PDO configuration defines them (plus the SYNC). Formulas: docs/hal.md.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "lwrctl/emulated/node.hpp"

namespace lwrctl::emulated {

struct BusTiming {
  bool fd{false};
  double nominal_bps{1e6};  // classic: the bit rate; FD: arbitration phase
  double data_bps{1e6};     // FD with bit rate switch: data phase
};

struct FrameBits {
  std::size_t nominal_bits{0};  // bits at the nominal (arbitration) rate
  std::size_t data_bits{0};     // FD: bits at the data rate (0 for classic)
  double seconds{0.0};
};

// Worst-case bit stuffing. Classic, n <= 8 bytes:
//   47 + 8n + floor((34 + 8n - 1) / 4) bits (incl. 3 bits interframe space).
// FD (FBFF, BRS), n a valid FD length: see docs/hal.md.
[[nodiscard]] FrameBits frame_bits(std::size_t bytes, const BusTiming& t) noexcept;
// Smallest valid CAN FD payload length >= n (0..8, 12, 16, 20, 24, 32, 48, 64).
[[nodiscard]] std::size_t fd_length(std::size_t n) noexcept;

struct BusLoad {
  std::size_t frames{0};
  std::size_t bits{0};  // nominal + data bits
  double seconds{0.0};
  double load{0.0};     // seconds / cycle
};

[[nodiscard]] BusLoad bus_load(std::span<const CycleFrame> frames, const BusTiming& t, double cycle_s) noexcept;
// The load of frames as they went on the bus (e.g. one cycle of a bus log), each in its
// own format: classic frames at nominal_bps, FD frames at nominal_bps / data_bps (the
// data phase at data_bps only with BRS).
[[nodiscard]] BusLoad bus_load(std::span<const can::Frame> frames, double nominal_bps, double data_bps,
                               double cycle_s) noexcept;

// The frames of one cycle on a bus carrying `nodes`: one SYNC (0 bytes, no counter)
// and every valid synchronous RPDO / TPDO of the nodes.
[[nodiscard]] std::vector<CycleFrame> cycle_frames(std::span<const Node* const> nodes);

}  // namespace lwrctl::emulated
