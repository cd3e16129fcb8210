#include "lwrctl/hal/cia301/pdo.hpp"

namespace lwrctl::hal::cia301 {

namespace {
constexpr std::uint32_t kMaxStdCanId = 0x7FF;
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

Status encode_pdo(const PdoMapping& m, std::uint32_t cob_id, std::span<const std::uint64_t> values,
                  can::Frame& out, PdoFormat format) noexcept {
  out = can::Frame{};
  if (validate(m) != Status::kOk || values.size() < m.count || cob_id > kMaxStdCanId) return Status::kInvalidArgument;
  out.id = cob_id;
  out.len = static_cast<std::uint8_t>(pdo_length(m));  // 0..8: a valid length in both formats
  if (format == PdoFormat::kFdBrs) out.flags = can::flag::kFd | can::flag::kBrs;
  std::size_t bit = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    const std::uint8_t n = m.entries[i].bits;
    const std::uint64_t v = values[i] & low_mask(n);
    if (bit % 8 == 0 && n % 8 == 0) {  // byte-aligned (every CiA 402 object): whole bytes, LSB first
      for (std::size_t k = 0; k < n / 8u; ++k) out.data[bit / 8 + k] = static_cast<std::uint8_t>(v >> (8 * k));
      bit += n;
      continue;
    }
    for (std::size_t k = 0; k < n; ++k, ++bit) {
      if (((v >> k) & 1u) != 0) out.data[bit / 8] = static_cast<std::uint8_t>(out.data[bit / 8] | (1u << (bit % 8)));
    }
  }
  return Status::kOk;
}

Status decode_pdo(const PdoMapping& m, std::uint32_t cob_id, const can::Frame& f,
                  std::span<std::uint64_t> values, PdoFormat format) noexcept {
  if (validate(m) != Status::kOk || values.size() < m.count) return Status::kInvalidArgument;
  if (f.id != cob_id || f.extended() || f.rtr() || f.fd() != (format == PdoFormat::kFdBrs)) return Status::kWrongCobId;
  const std::size_t need = pdo_length(m);
  if (f.len < need) return Status::kTooShort;  // §7.2.2.2: not processed, EMCY 0x8210
  if (f.len > need) return Status::kTooLong;   // EMCY 0x8220 (length exceeded)
  std::size_t bit = 0;
  for (std::size_t i = 0; i < m.count; ++i) {
    std::uint64_t v = 0;
    const std::uint8_t n = m.entries[i].bits;
    if (bit % 8 == 0 && n % 8 == 0) {  // byte-aligned: whole bytes, LSB first
      for (std::size_t k = 0; k < n / 8u; ++k) v |= static_cast<std::uint64_t>(f.data[bit / 8 + k]) << (8 * k);
      bit += n;
      values[i] = v;
      continue;
    }
    for (std::size_t k = 0; k < n; ++k, ++bit) {
      if (((static_cast<unsigned>(f.data[bit / 8]) >> (bit % 8)) & 1u) != 0) v |= std::uint64_t{1} << k;
    }
    values[i] = v;
  }
  return Status::kOk;
}

std::int64_t sign_extend(std::uint64_t raw, std::uint8_t bits) noexcept {
  if (bits == 0) return 0;
  if (bits >= 64) return static_cast<std::int64_t>(raw);
  const std::uint64_t v = raw & low_mask(bits);
  const std::uint64_t sign = std::uint64_t{1} << (bits - 1u);
  return static_cast<std::int64_t>((v ^ sign)) - static_cast<std::int64_t>(sign);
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
