#include "lwrctl/hal/cia301/sdo.hpp"

#include <array>

#include "lwrctl/hal/cia301/cob_id.hpp"

namespace lwrctl::hal::cia301 {

// ------------------------------------------------------------------ abort codes
namespace {
// CiA 301 v4.2.0 Table 22, in the standard's order and wording.
constexpr std::array<SdoAbortInfo, kSdoAbortCount> kAbortTable = {{
    {SdoAbort::kToggleBitNotAlternated, "Toggle bit not alternated"},
    {SdoAbort::kProtocolTimedOut, "SDO protocol timed out"},
    {SdoAbort::kCommandSpecifierInvalid, "Client/server command specifier not valid or unknown"},
    {SdoAbort::kInvalidBlockSize, "Invalid block size (block mode only)"},
    {SdoAbort::kInvalidSequenceNumber, "Invalid sequence number (block mode only)"},
    {SdoAbort::kCrcError, "CRC error (block mode only)"},
    {SdoAbort::kOutOfMemory, "Out of memory"},
    {SdoAbort::kUnsupportedAccess, "Unsupported access to an object"},
    {SdoAbort::kWriteOnly, "Attempt to read a write only object"},
    {SdoAbort::kReadOnly, "Attempt to write a read only object"},
    {SdoAbort::kObjectDoesNotExist, "Object does not exist in the object dictionary"},
    {SdoAbort::kCannotBeMapped, "Object cannot be mapped to the PDO"},
    {SdoAbort::kPdoLengthExceeded, "The number and length of the objects to be mapped would exceed PDO length"},
    {SdoAbort::kGeneralParameterIncompatibility, "General parameter incompatibility reason"},
    {SdoAbort::kGeneralInternalIncompatibility, "General internal incompatibility in the device"},
    {SdoAbort::kHardwareError, "Access failed due to a hardware error"},
    {SdoAbort::kLengthMismatch, "Data type does not match, length of service parameter does not match"},
    {SdoAbort::kLengthTooHigh, "Data type does not match, length of service parameter too high"},
    {SdoAbort::kLengthTooLow, "Data type does not match, length of service parameter too low"},
    {SdoAbort::kSubIndexDoesNotExist, "Sub-index does not exist"},
    {SdoAbort::kInvalidValue, "Invalid value for parameter (download only)"},
    {SdoAbort::kValueTooHigh, "Value of parameter written too high (download only)"},
    {SdoAbort::kValueTooLow, "Value of parameter written too low (download only)"},
    {SdoAbort::kMaxLessThanMin, "Maximum value is less than minimum value"},
    {SdoAbort::kResourceNotAvailable, "Resource not available: SDO connection"},
    {SdoAbort::kGeneralError, "General error"},
    {SdoAbort::kCannotTransfer, "Data cannot be transferred or stored to the application"},
    {SdoAbort::kCannotTransferLocalControl,
     "Data cannot be transferred or stored to the application because of local control"},
    {SdoAbort::kCannotTransferDeviceState,
     "Data cannot be transferred or stored to the application because of the present device state"},
    {SdoAbort::kNoObjectDictionary,
     "Object dictionary dynamic generation fails or no object dictionary is present"},
    {SdoAbort::kNoDataAvailable, "No data available"},
}};

const SdoAbortInfo* find_abort(std::uint32_t raw) noexcept {
  for (const SdoAbortInfo& a : kAbortTable) {
    if (static_cast<std::uint32_t>(a.code) == raw) return &a;
  }
  return nullptr;
}

void put_u16(can::Frame& f, std::size_t at, std::uint16_t v) noexcept {
  f.data[at] = static_cast<std::uint8_t>(v & 0xFFu);
  f.data[at + 1] = static_cast<std::uint8_t>(v >> 8);
}
void put_u32(can::Frame& f, std::size_t at, std::uint32_t v) noexcept {
  for (std::size_t i = 0; i < 4; ++i) f.data[at + i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}
std::uint16_t get_u16(const can::Frame& f, std::size_t at) noexcept {
  return static_cast<std::uint16_t>(f.data[at] | (f.data[at + 1] << 8));
}
// now + timeout without wrapping: a huge timeout means "never", not "already expired".
std::uint64_t deadline(std::uint64_t now_ns, std::uint64_t timeout_ns) noexcept {
  return timeout_ns > UINT64_MAX - now_ns ? UINT64_MAX : now_ns + timeout_ns;
}
std::uint32_t get_u32(const can::Frame& f, std::size_t at) noexcept {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(f.data[at + i]) << (8 * i);
  return v;
}

void start_frame(can::Frame& f, std::uint32_t id, std::uint8_t cs, std::uint16_t index, std::uint8_t sub) noexcept {
  f = can::Frame{};
  f.id = id;
  f.len = sdo::kFrameLength;  // §7.2.4.3: SDO frames always carry 8 bytes (unused ones 0)
  f.data[0] = cs;
  put_u16(f, 1, index);
  f.data[3] = sub;
}
}  // namespace

const SdoAbortInfo* sdo_abort_table() noexcept { return kAbortTable.data(); }
bool is_known_sdo_abort(std::uint32_t raw) noexcept { return find_abort(raw) != nullptr; }
const char* sdo_abort_name(std::uint32_t raw) noexcept {
  const SdoAbortInfo* a = find_abort(raw);
  return a != nullptr ? a->name : "unknown SDO abort code";
}

// ------------------------------------------------------------------ frames
Status encode_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                               std::uint8_t size, can::Frame& out) noexcept {
  out = can::Frame{};
  if (!is_valid_node_id(node) || size < 1 || size > 4) return Status::kInvalidArgument;
  // §7.2.4.3.3: ccs = 1, n = 4 - size, e = 1, s = 1 (0x2F/0x2B/0x27/0x23 for 1/2/3/4 bytes).
  const auto cs = static_cast<std::uint8_t>((sdo::kCcsInitiateDownload << sdo::kCsShift) |
                                            ((4 - size) << sdo::kSizeNShift) | sdo::kExpedited | sdo::kSizeIndicated);
  start_frame(out, cob::kSdoRxBase + node, cs, index, sub);
  const std::uint32_t masked = size == 4 ? value : (value & ((1u << (8u * size)) - 1u));
  put_u32(out, 4, masked);
  return Status::kOk;
}

Status encode_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub, can::Frame& out) noexcept {
  out = can::Frame{};
  if (!is_valid_node_id(node)) return Status::kInvalidArgument;
  // §7.2.4.3.6: ccs = 2, the rest of byte 0 reserved (0) -> 0x40.
  start_frame(out, cob::kSdoRxBase + node, static_cast<std::uint8_t>(sdo::kCcsInitiateUpload << sdo::kCsShift), index,
              sub);
  return Status::kOk;
}

Status encode_abort(std::uint8_t node, bool to_server, std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                    can::Frame& out) noexcept {
  out = can::Frame{};
  if (!is_valid_node_id(node)) return Status::kInvalidArgument;
  start_frame(out, (to_server ? cob::kSdoRxBase : cob::kSdoTxBase) + node, sdo::kAbort, index, sub);
  put_u32(out, 4, code);
  return Status::kOk;
}

// ------------------------------------------------------------------ client
Status SdoClient::start_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                 std::uint8_t size, std::uint64_t now_ns, std::uint64_t timeout_ns,
                                 can::Frame& request) noexcept {
  if (busy()) return Status::kBusy;
  if (const Status s = encode_download_request(node, index, sub, value, size, request); s != Status::kOk) return s;
  begin(SdoTransfer::kDownload, node, index, sub, now_ns, timeout_ns);
  return Status::kOk;
}

Status SdoClient::start_upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint64_t now_ns,
                               std::uint64_t timeout_ns, can::Frame& request) noexcept {
  if (busy()) return Status::kBusy;
  if (const Status s = encode_upload_request(node, index, sub, request); s != Status::kOk) return s;
  begin(SdoTransfer::kUpload, node, index, sub, now_ns, timeout_ns);
  return Status::kOk;
}

void SdoClient::begin(SdoTransfer transfer, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                      std::uint64_t now_ns, std::uint64_t timeout_ns) noexcept {
  state_ = transfer;
  node_ = node;
  index_ = index;
  sub_ = sub;
  deadline_ns_ = deadline(now_ns, timeout_ns);
  value_ = 0;
  size_ = 0;
  abort_code_ = 0;
}

SdoRx SdoClient::fail(std::uint32_t code, can::Frame& abort_out) noexcept {
  state_ = SdoTransfer::kFailed;
  abort_code_ = code;
  (void)encode_abort(node_, true, index_, sub_, code, abort_out);  // node_ was validated at start
  return SdoRx::kProtocolError;
}

SdoRx SdoClient::on_frame(const can::Frame& f, can::Frame& abort_out) noexcept {
  if (!busy() || f.id != cob::kSdoTxBase + node_ || f.extended() || f.rtr() || f.fd()) return SdoRx::kIgnored;
  // A response from our server. Every malformed one ends the transfer with an abort:
  // the server's state is unknown afterwards (§7.2.4.3.17).
  if (f.len != sdo::kFrameLength) return fail(static_cast<std::uint32_t>(SdoAbort::kGeneralError), abort_out);
  const std::uint8_t cs = f.data[0];
  const auto scs = static_cast<std::uint8_t>((cs & sdo::kCsMask) >> sdo::kCsShift);
  const bool mux_ok = get_u16(f, 1) == index_ && f.data[3] == sub_;
  if (cs == sdo::kAbort) {
    // An abort names the multiplexer of the transfer it ends; a mismatching one is a
    // protocol error of its own, still the transfer is over.
    state_ = SdoTransfer::kAborted;
    abort_code_ = get_u32(f, 4);
    return SdoRx::kServerAborted;
  }
  if (state_ == SdoTransfer::kDownload) {
    // §7.2.4.3.3 initiate download response: scs = 3, bits 4-0 reserved (0) -> 0x60.
    if (scs != sdo::kScsInitiateDownload || (cs & ~sdo::kCsMask) != 0) {
      return fail(static_cast<std::uint32_t>(SdoAbort::kCommandSpecifierInvalid), abort_out);
    }
    if (!mux_ok) return fail(static_cast<std::uint32_t>(SdoAbort::kGeneralError), abort_out);
    state_ = SdoTransfer::kDone;
    return SdoRx::kCompleted;
  }
  // Upload: §7.2.4.3.6 initiate upload response, scs = 2.
  if (scs != sdo::kScsInitiateUpload || (cs & sdo::kToggle) != 0) {
    return fail(static_cast<std::uint32_t>(SdoAbort::kCommandSpecifierInvalid), abort_out);
  }
  if (!mux_ok) return fail(static_cast<std::uint32_t>(SdoAbort::kGeneralError), abort_out);
  if ((cs & sdo::kExpedited) == 0) {
    // Segmented upload (e = 0): not implemented; abort so the server frees its channel.
    (void)fail(static_cast<std::uint32_t>(SdoAbort::kCommandSpecifierInvalid), abort_out);
    return SdoRx::kProtocolError;
  }
  const std::uint32_t raw = get_u32(f, 4);
  if ((cs & sdo::kSizeIndicated) != 0) {
    const auto size = static_cast<std::uint8_t>(4 - ((cs & sdo::kSizeNMask) >> sdo::kSizeNShift));
    size_ = size;
    value_ = size == 4 ? raw : (raw & ((1u << (8u * size)) - 1u));
  } else {
    size_ = 0;  // e = 1, s = 0: 4 bytes of unspecified length
    value_ = raw;
  }
  state_ = SdoTransfer::kDone;
  return SdoRx::kCompleted;
}

bool SdoClient::check_timeout(std::uint64_t now_ns, can::Frame& abort_out) noexcept {
  if (!busy() || now_ns < deadline_ns_) return false;
  (void)fail(static_cast<std::uint32_t>(SdoAbort::kProtocolTimedOut), abort_out);
  state_ = SdoTransfer::kTimedOut;
  return true;
}

}  // namespace lwrctl::hal::cia301
