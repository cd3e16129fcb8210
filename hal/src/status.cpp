#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal {

const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kQueueFull: return "queue full";
    case Status::kBusOff: return "bus-off";
    case Status::kInvalidFrame: return "invalid frame";
    case Status::kInvalidArgument: return "invalid argument";
    case Status::kTooShort: return "too short";
    case Status::kTooLong: return "too long";
    case Status::kWrongCobId: return "wrong COB-ID";
    case Status::kBadCommand: return "bad command";
    case Status::kBadValue: return "bad value";
    case Status::kNonFinite: return "non-finite";
    case Status::kClamped: return "clamped";
    case Status::kBusy: return "busy";
    case Status::kNoSpace: return "no space";
    case Status::kParseError: return "parse error";
    case Status::kUnsupported: return "unsupported";
  }
  return "unknown status";
}

}  // namespace lwrctl::hal
