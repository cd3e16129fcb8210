#pragma once
// Result of every fallible call of the hal core. The core has no exceptions
// (lwrctl_embedded: -fno-exceptions), so errors are values; the enum itself is
// [[nodiscard]], so an ignored result is a compile error under -Werror.
#include <cstdint>

namespace lwrctl::hal {

enum class [[nodiscard]] Status : std::uint8_t {
  kOk = 0,
  kQueueFull,        // transmit queue full: the frame was not sent (counted as tx dropped)
  kBusOff,           // the controller is bus-off and sends nothing
  kInvalidFrame,     // id out of range, length not a valid (FD) length, RTR with FD, ...
  kInvalidArgument,  // node id, index, size, ... out of its range
  kTooShort,         // frame shorter than the protocol requires
  kTooLong,          // frame longer than the protocol allows
  kWrongCobId,       // frame is not of this protocol / node
  kBadCommand,       // unknown command specifier / state byte
  kBadValue,         // value outside its defined range
  kNonFinite,        // NaN or infinity given; the output was set to its safe value
  kClamped,          // value was saturated to the representable range
  kBusy,             // a transfer is already in progress
  kNoSpace,          // caller-supplied buffer or fixed table is too small
  kParseError,       // text is not in the expected format
  kUnsupported,      // valid protocol feature that this implementation does not do
};

// Name of a status, for logs and test messages (a string literal, no allocation).
const char* to_string(Status s) noexcept;

}  // namespace lwrctl::hal
