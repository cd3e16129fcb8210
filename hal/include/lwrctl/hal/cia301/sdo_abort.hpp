#pragma once
// SDO abort codes, CiA 301 v4.2.0 §7.2.4.3.17, Table 22 (every code the standard
// defines). Sent as UNSIGNED32, little-endian, in bytes 4..7 of the abort frame.
#include <cstddef>
#include <cstdint>

namespace lwrctl::hal::cia301 {

enum class SdoAbort : std::uint32_t {
  kToggleBitNotAlternated = 0x05030000,
  kProtocolTimedOut = 0x05040000,
  kCommandSpecifierInvalid = 0x05040001,
  kInvalidBlockSize = 0x05040002,
  kInvalidSequenceNumber = 0x05040003,
  kCrcError = 0x05040004,
  kOutOfMemory = 0x05040005,
  kUnsupportedAccess = 0x06010000,
  kWriteOnly = 0x06010001,
  kReadOnly = 0x06010002,
  kObjectDoesNotExist = 0x06020000,
  kCannotBeMapped = 0x06040041,
  kPdoLengthExceeded = 0x06040042,
  kGeneralParameterIncompatibility = 0x06040043,
  kGeneralInternalIncompatibility = 0x06040047,
  kHardwareError = 0x06060000,
  kLengthMismatch = 0x06070010,
  kLengthTooHigh = 0x06070012,
  kLengthTooLow = 0x06070013,
  kSubIndexDoesNotExist = 0x06090011,
  kInvalidValue = 0x06090030,
  kValueTooHigh = 0x06090031,
  kValueTooLow = 0x06090032,
  kMaxLessThanMin = 0x06090036,
  kResourceNotAvailable = 0x060A0023,
  kGeneralError = 0x08000000,
  kCannotTransfer = 0x08000020,
  kCannotTransferLocalControl = 0x08000021,
  kCannotTransferDeviceState = 0x08000022,
  kNoObjectDictionary = 0x08000023,
  kNoDataAvailable = 0x08000024,
};

struct SdoAbortInfo {
  SdoAbort code;
  const char* name;  // the wording of CiA 301 Table 22
};

// The whole table (for exhaustive tests and for logs).
inline constexpr std::size_t kSdoAbortCount = 31;
[[nodiscard]] const SdoAbortInfo* sdo_abort_table() noexcept;

// true when `raw` is one of the codes of Table 22.
[[nodiscard]] bool is_known_sdo_abort(std::uint32_t raw) noexcept;
// The name of a code; "unknown SDO abort code" for values outside Table 22 (manufacturer
// codes and garbage decode to this defined string, never to a crash).
[[nodiscard]] const char* sdo_abort_name(std::uint32_t raw) noexcept;

}  // namespace lwrctl::hal::cia301
