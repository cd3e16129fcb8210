#pragma once
// Emergency objects, CiA 301 v4.2.0 §7.2.7: COB-ID 0x080 + node (0x081..0x0FF; 0x080
// itself is SYNC), 8 bytes: emergency error code (UNSIGNED16, LE), error register
// (object 0x1001), 5 manufacturer-specific bytes. Error code classes: Table 21.
#include <array>
#include <cstddef>
#include <cstdint>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::cia301 {

// Error code classes (the high byte / high nibble of Table 21).
enum class EmcyClass : std::uint8_t {
  kNoError,          // 00xx error reset or no error
  kGeneric,          // 10xx
  kCurrent,          // 2xxx (21xx input side, 22xx inside, 23xx output side)
  kVoltage,          // 3xxx (31xx mains, 32xx inside, 33xx output)
  kTemperature,      // 4xxx (41xx ambient, 42xx device)
  kDeviceHardware,   // 50xx
  kDeviceSoftware,   // 6xxx (61xx internal, 62xx user, 63xx data set)
  kAdditionalModules,// 70xx
  kMonitoring,       // 80xx generic monitoring
  kCommunication,    // 81xx communication (CAN overrun, error passive, heartbeat, ...)
  kProtocol,         // 82xx protocol error (PDO length, unexpected SYNC length, ...)
  kExternal,         // 90xx
  kAdditionalFunctions, // F0xx
  kDeviceSpecific,   // FFxx
  kUnknown,          // codes outside Table 21 (e.g. Axxx, Fxxx other than F0/FF)
};
[[nodiscard]] EmcyClass emcy_class(std::uint16_t code) noexcept;
[[nodiscard]] const char* to_string(EmcyClass c) noexcept;
// Name of the codes CiA 301 defines individually (8110 CAN overrun, ... 8250 RPDO
// timeout); else the class name.
[[nodiscard]] const char* emcy_code_name(std::uint16_t code) noexcept;

// Error register bits (object 0x1001, §7.5.2.2).
namespace error_register {
inline constexpr std::uint8_t kGeneric = 0x01;
inline constexpr std::uint8_t kCurrent = 0x02;
inline constexpr std::uint8_t kVoltage = 0x04;
inline constexpr std::uint8_t kTemperature = 0x08;
inline constexpr std::uint8_t kCommunication = 0x10;
inline constexpr std::uint8_t kDeviceProfile = 0x20;
inline constexpr std::uint8_t kManufacturer = 0x80;
}  // namespace error_register

struct Emcy {
  std::uint8_t node{0};
  std::uint16_t code{0};
  std::uint8_t error_register{0};
  std::array<std::uint8_t, 5> manufacturer{};
};

[[nodiscard]] Status encode_emcy(const Emcy& e, can::Frame& out) noexcept;
// kWrongCobId (not 0x081..0x0FF, extended, RTR), kTooShort / kTooLong (not 8 bytes).
[[nodiscard]] Status decode_emcy(const can::Frame& f, Emcy& out) noexcept;

// Keeps the last EMCY of every node (1..127) and counts them.
class EmcyConsumer {
 public:
  // kOk when consumed; the decode error otherwise (kWrongCobId: not an EMCY).
  [[nodiscard]] Status on_frame(const can::Frame& f) noexcept;
  // Last EMCY of `node` (code 0 when none or after an error reset).
  [[nodiscard]] Emcy last(std::uint8_t node) const noexcept;
  [[nodiscard]] std::uint32_t count(std::uint8_t node) const noexcept;
  // true when the last EMCY of `node` is an error (code != 0x0000 "error reset").
  [[nodiscard]] bool in_error(std::uint8_t node) const noexcept;
  [[nodiscard]] std::uint32_t rejected() const noexcept { return rejected_; }

 private:
  std::array<Emcy, 128> last_{};
  std::array<std::uint32_t, 128> count_{};
  std::uint32_t rejected_{0};
};

}  // namespace lwrctl::hal::cia301
