#pragma once
// PDOs, CiA 301 v4.2.0 §7.2.2: encoding/decoding from a mapping table and the SDO
// step list that configures a mapping on a device.
//  - Mapping entries (objects 0x1600.. RPDO, 0x1A00.. TPDO, §7.5.2.36/38): UNSIGNED32 =
//    index (bits 31-16) | sub-index (bits 15-8) | length in bits (bits 7-0).
//  - The mapped objects are packed in mapping order, least significant bit first, into
//    a little-endian bit string (§7.2.2.1 / §7.1.2 "data types are transmitted LSB first").
//  - Communication parameter COB-ID (0x1400../0x1800.. sub 1, §7.5.2.35/37): bit 31
//    valid (0 = PDO exists / is valid), bit 30 RTR (TPDO: 1 = no RTR allowed), bit 29
//    frame (1 = 29-bit CAN-ID).
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::cia301 {

inline constexpr std::size_t kMaxPdoEntries = 8;   // classic CAN: up to 8 bytes of data
inline constexpr std::size_t kMaxPdoBits = 64;

namespace pdo {
inline constexpr std::uint32_t kCobIdInvalid = 0x80000000u;  // bit 31: PDO not valid
inline constexpr std::uint32_t kCobIdNoRtr = 0x40000000u;    // bit 30
inline constexpr std::uint32_t kCobIdExtended = 0x20000000u; // bit 29
inline constexpr std::uint16_t kRpdoCommBase = 0x1400;
inline constexpr std::uint16_t kRpdoMapBase = 0x1600;
inline constexpr std::uint16_t kTpdoCommBase = 0x1800;
inline constexpr std::uint16_t kTpdoMapBase = 0x1A00;
inline constexpr std::uint16_t kMaxPdoNumber = 512;           // 0x1400..0x15FF
inline constexpr std::uint8_t kSubCobId = 1;
inline constexpr std::uint8_t kSubTransmissionType = 2;
// Transmission types (§7.5.2.35 Table 71): 0 synchronous acyclic, 1..240 every n-th
// SYNC, 252/253 RTR-only, 254/255 event-driven (manufacturer / profile specific).
inline constexpr std::uint8_t kTransmissionSyncAcyclic = 0;
inline constexpr std::uint8_t kTransmissionSyncMax = 240;
inline constexpr std::uint8_t kTransmissionEventManufacturer = 254;
inline constexpr std::uint8_t kTransmissionEventProfile = 255;
}  // namespace pdo

struct PdoEntry {
  std::uint16_t index{0};
  std::uint8_t sub{0};
  std::uint8_t bits{0};  // 1..64
};

struct PdoMapping {
  std::array<PdoEntry, kMaxPdoEntries> entries{};
  std::uint8_t count{0};
};

[[nodiscard]] constexpr std::uint32_t mapping_word(const PdoEntry& e) noexcept {
  return (static_cast<std::uint32_t>(e.index) << 16) | (static_cast<std::uint32_t>(e.sub) << 8) | e.bits;
}
[[nodiscard]] constexpr PdoEntry mapping_entry(std::uint32_t word) noexcept {
  return PdoEntry{static_cast<std::uint16_t>(word >> 16), static_cast<std::uint8_t>((word >> 8) & 0xFFu),
                  static_cast<std::uint8_t>(word & 0xFFu)};
}

// kInvalidArgument: more than kMaxPdoEntries, an entry of 0 or > 64 bits, or more than
// 64 bits in total (abort 0x06040042 on a real device).
[[nodiscard]] Status validate(const PdoMapping& m) noexcept;
// Total mapped bits and the frame length in bytes (ceil(bits / 8)).
[[nodiscard]] std::size_t mapped_bits(const PdoMapping& m) noexcept;
[[nodiscard]] std::size_t pdo_length(const PdoMapping& m) noexcept;

// Frame format of the PDOs (and of the SYNC that triggers them). Classic CANopen
// (CiA 301) PDOs are classic frames; on a CAN FD bus the same PDOs travel as FD frames
// with the bit rate switch (FDF + BRS), which shortens the data phase (docs/hal.md "Bus
// budget"). SDO, NMT, heartbeat and EMCY stay classic frames on either bus (an FD
// controller receives both formats).
enum class PdoFormat : std::uint8_t { kClassic, kFdBrs };

// values[i] holds entry i's raw bit pattern in its low `bits` bits (higher bits are
// ignored, so a sign-extended negative value is fine). kInvalidArgument for a bad
// mapping or fewer values than entries.
[[nodiscard]] Status encode_pdo(const PdoMapping& m, std::uint32_t cob_id, std::span<const std::uint64_t> values,
                                can::Frame& out, PdoFormat format = PdoFormat::kClassic) noexcept;
// kWrongCobId (id, extended, RTR, or a frame format other than `format`: an FD frame
// where classic is expected or the reverse; BRS is not checked, it is bus timing), kTooShort (fewer bytes than mapped:
// EMCY 0x8210 on a device, §7.2.2.2), kTooLong (more bytes: EMCY 0x8220), kInvalidArgument.
// values[i] = raw bit pattern, zero-extended; see sign_extend().
[[nodiscard]] Status decode_pdo(const PdoMapping& m, std::uint32_t cob_id, const can::Frame& f,
                                std::span<std::uint64_t> values, PdoFormat format = PdoFormat::kClassic) noexcept;
// Two's complement value of the low `bits` bits of `raw` (0 bits: 0).
[[nodiscard]] constexpr std::int64_t sign_extend(std::uint64_t raw, std::uint8_t bits) noexcept {
  if (bits == 0) return 0;
  if (bits >= 64) return static_cast<std::int64_t>(raw);
  const std::uint64_t v = raw & ((std::uint64_t{1} << bits) - 1u);
  const std::uint64_t sign = std::uint64_t{1} << (bits - 1u);
  return static_cast<std::int64_t>(v ^ sign) - static_cast<std::int64_t>(sign);
}

// A validated mapping as the cyclic path uses it. The mapped objects form one
// little-endian bit string of at most 64 bits, entry 0 in the least significant bits
// (§7.2.2.1, §7.1.2), so bit k of the string is bit k of the frame's first 8 data bytes
// read as a little-endian UNSIGNED64, and entry i is (word >> shift[i]) & mask[i]. The
// offsets, masks and the frame length are fixed by the mapping: make_layout() computes
// them once when the mapping is set, instead of validating and summing the mapping in
// every frame (encode_pdo / decode_pdo on a PdoMapping do exactly that, through this).
struct PdoLayout {
  std::array<std::uint64_t, kMaxPdoEntries> mask{};
  std::array<std::uint8_t, kMaxPdoEntries> shift{};
  std::uint8_t count{0};
  std::uint8_t length{0};  // bytes: ceil(mapped bits / 8)
};
// kInvalidArgument (and an empty layout) when validate(m) fails.
[[nodiscard]] Status make_layout(const PdoMapping& m, PdoLayout& out) noexcept;

namespace detail {
// The first 8 data bytes as a little-endian UNSIGNED64 (CAN data is LSB first, §7.1.2):
// one 8-byte copy on a little-endian target (the host, the Cortex-M7, aarch64), byte by
// byte elsewhere.
[[nodiscard]] inline std::uint64_t load_le64(const can::Frame& f) noexcept {
  std::uint64_t w = 0;
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(&w, f.data.data(), sizeof w);
  } else {
    for (std::size_t k = 0; k < 8; ++k) w |= static_cast<std::uint64_t>(f.data[k]) << (8 * k);
  }
  return w;
}
inline void store_le64(std::uint64_t w, can::Frame& f) noexcept {
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(f.data.data(), &w, sizeof w);
  } else {
    for (std::size_t k = 0; k < 8; ++k) f.data[k] = static_cast<std::uint8_t>(w >> (8 * k));
  }
}
inline constexpr std::uint32_t kMaxStdCanId = 0x7FF;
}  // namespace detail

// encode_pdo / decode_pdo on a layout from make_layout(): the same frames, values and
// statuses as on its mapping (kInvalidArgument for fewer values than entries or a COB-ID
// beyond 11 bits; decode: kWrongCobId, kTooShort, kTooLong as above).
// encode_pdo into a frame that is all zero past its id, flags, length and first 8 data
// bytes, such as one this function (or encode_pdo) filled before and nothing else wrote
// since: the same frame as encode_pdo, without clearing its 80 bytes again (a cyclic
// writer encodes 7 RPDOs per cycle into one frame).
[[nodiscard]] inline Status encode_pdo_into(const PdoLayout& l, std::uint32_t cob_id,
                                            std::span<const std::uint64_t> values, can::Frame& out,
                                            PdoFormat format = PdoFormat::kClassic) noexcept {
  if (values.size() < l.count || cob_id > detail::kMaxStdCanId) {
    out = can::Frame{};
    return Status::kInvalidArgument;
  }
  out.id = cob_id;
  out.len = l.length;  // 0..8: a valid length in both formats
  out.flags = format == PdoFormat::kFdBrs
                  ? static_cast<std::uint8_t>(can::flag::kFd | can::flag::kBrs)
                  : std::uint8_t{0};
  std::uint64_t w = 0;
  for (std::size_t i = 0; i < l.count; ++i) w |= (values[i] & l.mask[i]) << l.shift[i];
  detail::store_le64(w, out);  // the bytes past the mapped bits stay 0
  return Status::kOk;
}
// The same for N values known at compile time: the entries as N unrolled shifts and masks
// (an entry past l.count has mask 0 and adds nothing), no loop over l.count.
template <std::size_t N>
[[nodiscard]] inline Status encode_pdo_into(const PdoLayout& l, std::uint32_t cob_id,
                                            const std::array<std::uint64_t, N>& values,
                                            can::Frame& out,
                                            PdoFormat format = PdoFormat::kClassic) noexcept {
  static_assert(N <= kMaxPdoEntries);
  if (N < l.count || cob_id > detail::kMaxStdCanId) {
    out = can::Frame{};
    return Status::kInvalidArgument;
  }
  out.id = cob_id;
  out.len = l.length;
  out.flags = format == PdoFormat::kFdBrs
                  ? static_cast<std::uint8_t>(can::flag::kFd | can::flag::kBrs)
                  : std::uint8_t{0};
  std::uint64_t w = 0;
  for (std::size_t i = 0; i < N; ++i) w |= (values[i] & l.mask[i]) << l.shift[i];
  detail::store_le64(w, out);
  return Status::kOk;
}
[[nodiscard]] inline Status encode_pdo(const PdoLayout& l, std::uint32_t cob_id,
                                       std::span<const std::uint64_t> values, can::Frame& out,
                                       PdoFormat format = PdoFormat::kClassic) noexcept {
  out = can::Frame{};
  return encode_pdo_into(l, cob_id, values, out, format);
}
// decode_pdo's checks of the frame (kWrongCobId, kTooShort, kTooLong) and, when they
// pass, its payload as the bit string `w`: entry i is pdo_entry(l, w, i).
[[nodiscard]] inline Status pdo_payload(const PdoLayout& l, std::uint32_t cob_id,
                                        const can::Frame& f, PdoFormat format,
                                        std::uint64_t& w) noexcept {
  // Not extended, not remote, FD exactly when the format is: one mask and compare.
  constexpr auto kFormatBits =
      static_cast<std::uint8_t>(can::flag::kExtended | can::flag::kRtr | can::flag::kFd);
  const std::uint8_t want = format == PdoFormat::kFdBrs ? can::flag::kFd : std::uint8_t{0};
  if (f.id != cob_id || (f.flags & kFormatBits) != want) return Status::kWrongCobId;
  if (f.len < l.length) return Status::kTooShort;  // §7.2.2.2: not processed, EMCY 0x8210
  if (f.len > l.length) return Status::kTooLong;   // EMCY 0x8220 (length exceeded)
  // Bytes len..7 may hold anything; every entry lies below len x 8 bits and is masked.
  w = detail::load_le64(f);
  return Status::kOk;
}
// Entry i's raw bit pattern (zero-extended); 0 for i >= l.count (the mask is 0 there).
[[nodiscard]] constexpr std::uint64_t pdo_entry(const PdoLayout& l, std::uint64_t w,
                                                std::size_t i) noexcept {
  return (w >> l.shift[i]) & l.mask[i];
}
[[nodiscard]] inline Status decode_pdo(const PdoLayout& l, std::uint32_t cob_id,
                                       const can::Frame& f, std::span<std::uint64_t> values,
                                       PdoFormat format = PdoFormat::kClassic) noexcept {
  if (values.size() < l.count) return Status::kInvalidArgument;
  std::uint64_t w = 0;
  if (const Status s = pdo_payload(l, cob_id, f, format, w); s != Status::kOk) return s;
  for (std::size_t i = 0; i < l.count; ++i) values[i] = pdo_entry(l, w, i);
  return Status::kOk;
}

// One SDO write (expedited download) of the configuration sequence.
struct SdoWrite {
  std::uint16_t index{0};
  std::uint8_t sub{0};
  std::uint32_t value{0};
  std::uint8_t size{0};  // bytes: 1, 2 or 4
};

enum class PdoDirection : std::uint8_t { kRpdo, kTpdo };

struct PdoConfig {
  PdoDirection direction{PdoDirection::kRpdo};
  std::uint16_t number{1};  // 1..512: RPDO1 -> 0x1400/0x1600, TPDO1 -> 0x1800/0x1A00
  std::uint32_t cob_id{0};  // 11-bit CAN-ID (bits 31/30/29 clear; added by the steps)
  std::uint8_t transmission_type{1};
  PdoMapping mapping{};
};

// Upper bound of steps: disable, transmission type, count 0, entries, count, enable.
inline constexpr std::size_t kMaxPdoConfigSteps = 5 + kMaxPdoEntries;

// The configuration sequence of §7.2.2.4 ("PDO mapping procedure"), in order:
//  1. COB-ID with bit 31 set: the PDO becomes invalid, so mapping may change;
//  2. transmission type (written while invalid: devices may refuse changes of a valid
//     PDO's communication parameters, §7.5.2.35);
//  3. mapping sub-index 0 = 0: mapping disabled;
//  4. the entries, sub-index 1..n;
//  5. mapping sub-index 0 = n: the device checks the mapping (abort 0x06040041/42 here);
//  6. COB-ID with bit 31 clear: PDO valid again.
// kInvalidArgument for a bad number, COB-ID, transmission type (241..251 reserved) or
// mapping; kNoSpace when `steps` is shorter than needed.
[[nodiscard]] Status pdo_config_steps(const PdoConfig& cfg, std::span<SdoWrite> steps, std::size_t& count) noexcept;

}  // namespace lwrctl::hal::cia301
