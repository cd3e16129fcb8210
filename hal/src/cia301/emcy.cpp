#include "lwrctl/hal/cia301/emcy.hpp"

#include "lwrctl/hal/cia301/cob_id.hpp"

namespace lwrctl::hal::cia301 {

namespace {
constexpr std::uint8_t kEmcyLength = 8;

struct ClassRow {
  std::uint16_t mask;
  std::uint16_t value;
  EmcyClass cls;
};
// CiA 301 Table 21, most specific first; the first match wins.
constexpr ClassRow kClassTable[] = {
    {0xFF00, 0x0000, EmcyClass::kNoError},
    {0xFF00, 0x1000, EmcyClass::kGeneric},
    {0xF000, 0x2000, EmcyClass::kCurrent},
    {0xF000, 0x3000, EmcyClass::kVoltage},
    {0xF000, 0x4000, EmcyClass::kTemperature},
    {0xFF00, 0x5000, EmcyClass::kDeviceHardware},
    {0xF000, 0x6000, EmcyClass::kDeviceSoftware},
    {0xFF00, 0x7000, EmcyClass::kAdditionalModules},
    {0xFF00, 0x8100, EmcyClass::kCommunication},
    {0xFF00, 0x8200, EmcyClass::kProtocol},
    {0xF000, 0x8000, EmcyClass::kMonitoring},
    {0xFF00, 0x9000, EmcyClass::kExternal},
    {0xFF00, 0xF000, EmcyClass::kAdditionalFunctions},
    {0xFF00, 0xFF00, EmcyClass::kDeviceSpecific},
};

struct CodeRow {
  std::uint16_t code;
  const char* name;
};
// The individually defined codes of Table 21 (communication and protocol).
constexpr CodeRow kCodeTable[] = {
    {0x0000, "error reset or no error"},
    {0x8110, "CAN overrun (objects lost)"},
    {0x8120, "CAN in error passive mode"},
    {0x8130, "Life guard error or heartbeat error"},
    {0x8140, "recovered from bus off"},
    {0x8150, "CAN-ID collision"},
    {0x8210, "PDO not processed due to length error"},
    {0x8220, "PDO length exceeded"},
    {0x8230, "DAM MPDO not processed, destination object not available"},
    {0x8240, "Unexpected SYNC data length"},
    {0x8250, "RPDO timeout"},
};
}  // namespace

EmcyClass emcy_class(std::uint16_t code) noexcept {
  for (const ClassRow& r : kClassTable) {
    if ((code & r.mask) == r.value) return r.cls;
  }
  return EmcyClass::kUnknown;
}

const char* to_string(EmcyClass c) noexcept {
  switch (c) {
    case EmcyClass::kNoError: return "no error";
    case EmcyClass::kGeneric: return "generic error";
    case EmcyClass::kCurrent: return "current";
    case EmcyClass::kVoltage: return "voltage";
    case EmcyClass::kTemperature: return "temperature";
    case EmcyClass::kDeviceHardware: return "device hardware";
    case EmcyClass::kDeviceSoftware: return "device software";
    case EmcyClass::kAdditionalModules: return "additional modules";
    case EmcyClass::kMonitoring: return "monitoring";
    case EmcyClass::kCommunication: return "monitoring: communication";
    case EmcyClass::kProtocol: return "monitoring: protocol error";
    case EmcyClass::kExternal: return "external error";
    case EmcyClass::kAdditionalFunctions: return "additional functions";
    case EmcyClass::kDeviceSpecific: return "device specific";
    case EmcyClass::kUnknown: return "unknown error class";
  }
  return "unknown error class";
}

const char* emcy_code_name(std::uint16_t code) noexcept {
  for (const CodeRow& r : kCodeTable) {
    if (r.code == code) return r.name;
  }
  return to_string(emcy_class(code));
}

Status encode_emcy(const Emcy& e, can::Frame& out) noexcept {
  out = can::Frame{};
  if (!is_valid_node_id(e.node)) return Status::kInvalidArgument;
  out.id = cob::kEmcyBase + e.node;
  out.len = kEmcyLength;
  out.data[0] = static_cast<std::uint8_t>(e.code & 0xFFu);
  out.data[1] = static_cast<std::uint8_t>(e.code >> 8);
  out.data[2] = e.error_register;
  for (std::size_t i = 0; i < e.manufacturer.size(); ++i) out.data[3 + i] = e.manufacturer[i];
  return Status::kOk;
}

Status decode_emcy(const can::Frame& f, Emcy& out) noexcept {
  if (f.extended() || f.rtr() || f.fd() || f.id < cob::kEmcyBase + kMinNodeId || f.id > cob::kEmcyBase + kMaxNodeId) {
    return Status::kWrongCobId;
  }
  // §7.2.7.3.1: the EMCY COB carries exactly 8 bytes.
  if (f.len < kEmcyLength) return Status::kTooShort;
  if (f.len > kEmcyLength) return Status::kTooLong;
  out = Emcy{};
  out.node = static_cast<std::uint8_t>(f.id - cob::kEmcyBase);
  out.code = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
  out.error_register = f.data[2];
  for (std::size_t i = 0; i < out.manufacturer.size(); ++i) out.manufacturer[i] = f.data[3 + i];
  return Status::kOk;
}

Status EmcyConsumer::on_frame(const can::Frame& f) noexcept {
  Emcy e{};
  const Status s = decode_emcy(f, e);
  if (s != Status::kOk) {
    if (s != Status::kWrongCobId) ++rejected_;
    return s;
  }
  last_[e.node] = e;
  ++count_[e.node];
  return Status::kOk;
}

Emcy EmcyConsumer::last(std::uint8_t node) const noexcept { return node <= kMaxNodeId ? last_[node] : Emcy{}; }
std::uint32_t EmcyConsumer::count(std::uint8_t node) const noexcept { return node <= kMaxNodeId ? count_[node] : 0u; }
bool EmcyConsumer::in_error(std::uint8_t node) const noexcept {
  return node <= kMaxNodeId && count_[node] > 0 && last_[node].code != 0;
}

}  // namespace lwrctl::hal::cia301
