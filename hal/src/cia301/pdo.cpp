#include "lwrctl/hal/cia301/pdo.hpp"

namespace lwrctl::hal::cia301 {

namespace {
using detail::kMaxStdCanId;
std::uint64_t low_mask(std::uint8_t bits) noexcept { return bits >= 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << bits) - 1u); }
}  // namespace

Status validate(const PdoMapping& m) noexcept {
  if (m.count > kMaxPdoEntries) return Status::kInvalidArgument;
  std::size_t total = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const std::uint8_t b = m.entries[i].bits;
    if (b == 0 || b > kMaxPdoBits) return Status::kInvalidArgument;
    total += b;
  }
  return total <= kMaxPdoBits ? Status::kOk : Status::kInvalidArgument;  // 0x06040042 on a device
}

std::size_t mapped_bits(const PdoMapping& m) noexcept {
  std::size_t total = 0;
  const std::size_t n = m.count <= kMaxPdoEntries ? m.count : kMaxPdoEntries;
  for (std::size_t i = 0; i < n; ++i) total += m.entries[i].bits;
  return total;
}

std::size_t pdo_length(const PdoMapping& m) noexcept { return (mapped_bits(m) + 7u) / 8u; }

Status make_layout(const PdoMapping& m, PdoLayout& out) noexcept {
  out = PdoLayout{};
  if (validate(m) != Status::kOk) return Status::kInvalidArgument;
  std::size_t bit = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    out.mask[i] = low_mask(m.entries[i].bits);
    out.shift[i] = static_cast<std::uint8_t>(bit);
    bit += m.entries[i].bits;
  }
  out.count = m.count;
  out.length = static_cast<std::uint8_t>(pdo_length(m));
  return Status::kOk;
}

Status encode_pdo(const PdoMapping& m, std::uint32_t cob_id, std::span<const std::uint64_t> values,
                  can::Frame& out, PdoFormat format) noexcept {
  PdoLayout l;
  if (make_layout(m, l) != Status::kOk) {
    out = can::Frame{};
    return Status::kInvalidArgument;
  }
  return encode_pdo(l, cob_id, values, out, format);
}

Status decode_pdo(const PdoMapping& m, std::uint32_t cob_id, const can::Frame& f,
                  std::span<std::uint64_t> values, PdoFormat format) noexcept {
  PdoLayout l;
  if (make_layout(m, l) != Status::kOk) return Status::kInvalidArgument;
  return decode_pdo(l, cob_id, f, values, format);
}

Status pdo_config_steps(const PdoConfig& cfg, std::span<SdoWrite> steps, std::size_t& count) noexcept {
  count = 0;
  if (cfg.number < 1 || cfg.number > pdo::kMaxPdoNumber || cfg.cob_id == 0 || cfg.cob_id > kMaxStdCanId) {
    return Status::kInvalidArgument;
  }
  const std::uint8_t tt = cfg.transmission_type;
  if (tt > pdo::kTransmissionSyncMax && tt < 252) return Status::kInvalidArgument;  // 241..251 reserved
  if (validate(cfg.mapping) != Status::kOk) return Status::kInvalidArgument;
  const std::size_t needed = 5u + cfg.mapping.count;
  if (steps.size() < needed) return Status::kNoSpace;
  const bool rpdo = cfg.direction == PdoDirection::kRpdo;
  const auto offset = static_cast<std::uint16_t>(cfg.number - 1u);
  const auto comm = static_cast<std::uint16_t>((rpdo ? pdo::kRpdoCommBase : pdo::kTpdoCommBase) + offset);
  const auto map = static_cast<std::uint16_t>((rpdo ? pdo::kRpdoMapBase : pdo::kTpdoMapBase) + offset);
  // TPDOs: no RTR (bit 30), the master does not use remote requests.
  const std::uint32_t cob = cfg.cob_id | (rpdo ? 0u : pdo::kCobIdNoRtr);
  std::size_t n = 0;
  steps[n++] = SdoWrite{comm, pdo::kSubCobId, cob | pdo::kCobIdInvalid, 4};
  steps[n++] = SdoWrite{comm, pdo::kSubTransmissionType, tt, 1};
  steps[n++] = SdoWrite{map, 0, 0, 1};
  for (std::size_t i = 0; i < cfg.mapping.count; ++i) {
    steps[n++] = SdoWrite{map, static_cast<std::uint8_t>(i + 1u), mapping_word(cfg.mapping.entries[i]), 4};
  }
  steps[n++] = SdoWrite{map, 0, cfg.mapping.count, 1};
  steps[n++] = SdoWrite{comm, pdo::kSubCobId, cob, 4};
  count = n;
  return Status::kOk;
}

}  // namespace lwrctl::hal::cia301
