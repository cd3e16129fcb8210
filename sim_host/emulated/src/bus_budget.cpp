#include "lwrctl/emulated/bus_budget.hpp"

namespace lwrctl::emulated {

std::size_t fd_length(std::size_t n) noexcept {
  constexpr std::size_t kLengths[] = {12, 16, 20, 24, 32, 48, 64};
  if (n <= 8) return n;
  for (std::size_t l : kLengths) {
    if (n <= l) return l;
  }
  return 64;
}

FrameBits frame_bits(std::size_t bytes, const BusTiming& t) noexcept {
  FrameBits b{};
  if (!t.fd) {
    const std::size_t n = bytes > 8 ? 8 : bytes;
    // SOF 1, id 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n, CRC 15 = 34 + 8n bits are stuffed;
    // CRC delimiter 1, ACK 2, EOF 7, IFS 3 are not.
    b.nominal_bits = 47 + 8 * n + (34 + 8 * n - 1) / 4;
    b.seconds = static_cast<double>(b.nominal_bits) / t.nominal_bps;
    return b;
  }
  const std::size_t n = fd_length(bytes);
  // Arbitration phase (nominal rate): SOF 1, id 11, RRS 1, IDE 1, FDF 1, res 1, BRS 1 = 17
  // bits, dynamically stuffed; after the CRC delimiter: ACK 1, ACK delimiter 1, EOF 7, IFS 3.
  constexpr std::size_t kArb = 17;
  const std::size_t arb_stuff = (kArb - 1) / 4;
  // Data phase (data rate): ESI 1, DLC 4, data 8n, dynamically stuffed together with the
  // arbitration bits; stuff count 4 + CRC 17 (n <= 16) or 21, with fixed stuff bits (one
  // before the stuff count, then one every 4 bits: 6 resp. 7); CRC delimiter 1.
  const std::size_t dyn = kArb + 5 + 8 * n;
  const std::size_t data_stuff = (dyn - 1) / 4 - arb_stuff;
  const std::size_t crc = n <= 16 ? 17 : 21;
  const std::size_t fixed_stuff = n <= 16 ? 6 : 7;
  b.nominal_bits = kArb + arb_stuff + 12;
  b.data_bits = 5 + 8 * n + data_stuff + 4 + crc + fixed_stuff + 1;
  b.seconds = static_cast<double>(b.nominal_bits) / t.nominal_bps + static_cast<double>(b.data_bits) / t.data_bps;
  return b;
}

namespace {
void add(BusLoad& l, const FrameBits& b) noexcept {
  ++l.frames;
  l.bits += b.nominal_bits + b.data_bits;
  l.seconds += b.seconds;
}
BusLoad finish(BusLoad l, double cycle_s) noexcept {
  l.load = cycle_s > 0.0 ? l.seconds / cycle_s : 0.0;
  return l;
}
}  // namespace

BusLoad bus_load(std::span<const CycleFrame> frames, const BusTiming& t, double cycle_s) noexcept {
  BusLoad l{};
  for (const CycleFrame& f : frames) add(l, frame_bits(f.bytes, t));
  return finish(l, cycle_s);
}

BusLoad bus_load(std::span<const can::Frame> frames, double nominal_bps, double data_bps, double cycle_s) noexcept {
  BusLoad l{};
  for (const can::Frame& f : frames) add(l, frame_bits(f.len, BusTiming{f.fd(), nominal_bps, f.brs() ? data_bps : nominal_bps}));
  return finish(l, cycle_s);
}

std::vector<CycleFrame> cycle_frames(std::span<const Node* const> nodes) {
  std::vector<CycleFrame> out;
  out.push_back(CycleFrame{0x080, 0, true});  // SYNC without counter
  for (const Node* n : nodes) n->cycle_frames(out);
  return out;
}

}  // namespace lwrctl::emulated
