#pragma once
// Expedited SDO client, CiA 301 v4.2.0 §7.2.4.3 (SDO protocols): requests to
// 0x600 + node, responses from 0x580 + node, always 8 bytes:
//   byte 0 command specifier, bytes 1-2 index (LE), byte 3 sub-index, bytes 4-7 data.
// Only expedited transfers (<= 4 bytes); the toggle bit belongs to segmented transfer and
// is not used here. A segmented upload response is answered with an abort
// (0x05040001) and reported as kUnsupported.
#include <cstdint>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::cia301 {

namespace sdo {
// Bits of byte 0 (§7.2.4.3.3 initiate download, §7.2.4.3.6 initiate upload).
inline constexpr std::uint8_t kCsMask = 0xE0;     // bits 7-5: ccs / scs
inline constexpr std::uint8_t kCsShift = 5;
inline constexpr std::uint8_t kSizeNMask = 0x0C;  // bits 3-2: n = 4 - data bytes (valid if e = s = 1)
inline constexpr std::uint8_t kSizeNShift = 2;
inline constexpr std::uint8_t kExpedited = 0x02;  // bit 1: e
inline constexpr std::uint8_t kSizeIndicated = 0x01;  // bit 0: s
inline constexpr std::uint8_t kToggle = 0x10;     // bit 4: t (segment protocols only)
// Client command specifiers (ccs).
inline constexpr std::uint8_t kCcsInitiateDownload = 1;
inline constexpr std::uint8_t kCcsInitiateUpload = 2;
// Server command specifiers (scs).
inline constexpr std::uint8_t kScsInitiateUpload = 2;
inline constexpr std::uint8_t kScsInitiateDownload = 3;
// Abort transfer (§7.2.4.3.17): cs = 4 in bits 7-5, the rest 0 -> byte 0x80.
inline constexpr std::uint8_t kAbort = 0x80;
inline constexpr std::uint8_t kFrameLength = 8;
}  // namespace sdo

// Encoders / decoders of single frames (also used by an emulated SDO server).
[[nodiscard]] Status encode_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                             std::uint32_t value, std::uint8_t size, can::Frame& out) noexcept;
[[nodiscard]] Status encode_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                           can::Frame& out) noexcept;
// Abort in either direction: to_server = true -> 0x600 + node, else 0x580 + node.
[[nodiscard]] Status encode_abort(std::uint8_t node, bool to_server, std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t code, can::Frame& out) noexcept;

enum class SdoTransfer : std::uint8_t {
  kIdle,        // nothing started yet
  kDownload,    // request sent, waiting for the response
  kUpload,
  kDone,        // finished; value()/size() hold the uploaded data
  kAborted,     // the server aborted: abort_code()
  kTimedOut,    // no response in time: we aborted with 0x05040000
  kFailed,      // protocol error: we aborted with abort_code()
};

// What on_frame() did with a frame.
enum class SdoRx : std::uint8_t {
  kIgnored,         // not a response of our server while a transfer runs
  kCompleted,       // transfer finished successfully
  kServerAborted,   // the server sent an abort
  kProtocolError,   // malformed / unexpected response: `abort_out` must be sent
};

class SdoClient {
 public:
  // Starts a transfer; `request` is the frame to send. kBusy while one runs,
  // kInvalidArgument for a bad node or size (download: 1..4 bytes).
  [[nodiscard]] Status start_download(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                      std::uint8_t size, std::uint64_t now_ns, std::uint64_t timeout_ns,
                                      can::Frame& request) noexcept;
  [[nodiscard]] Status start_upload(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint64_t now_ns,
                                    std::uint64_t timeout_ns, can::Frame& request) noexcept;
  // Feed every received frame. On kProtocolError the transfer ends (kFailed) and
  // `abort_out` holds the abort frame for the server.
  [[nodiscard]] SdoRx on_frame(const can::Frame& f, can::Frame& abort_out) noexcept;
  // true when the running transfer passed its deadline: it ends (kTimedOut) and
  // `abort_out` holds the abort (0x05040000, §7.2.4.3.17) to send.
  [[nodiscard]] bool check_timeout(std::uint64_t now_ns, can::Frame& abort_out) noexcept;

  [[nodiscard]] SdoTransfer state() const noexcept { return state_; }
  [[nodiscard]] bool busy() const noexcept { return state_ == SdoTransfer::kDownload || state_ == SdoTransfer::kUpload; }
  [[nodiscard]] std::uint32_t value() const noexcept { return value_; }  // upload result, LE bytes
  [[nodiscard]] std::uint8_t size() const noexcept { return size_; }     // 0 = size not indicated
  [[nodiscard]] std::uint32_t abort_code() const noexcept { return abort_code_; }

 private:
  // The state of a transfer that has just been requested.
  void begin(SdoTransfer transfer, std::uint8_t node, std::uint16_t index, std::uint8_t sub,
             std::uint64_t now_ns, std::uint64_t timeout_ns) noexcept;
  [[nodiscard]] SdoRx fail(std::uint32_t code, can::Frame& abort_out) noexcept;

  SdoTransfer state_{SdoTransfer::kIdle};
  std::uint8_t node_{0};
  std::uint16_t index_{0};
  std::uint8_t sub_{0};
  std::uint64_t deadline_ns_{0};
  std::uint32_t value_{0};
  std::uint8_t size_{0};
  std::uint32_t abort_code_{0};
};

}  // namespace lwrctl::hal::cia301
