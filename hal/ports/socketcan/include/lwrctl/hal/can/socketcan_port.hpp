#pragma once
// can::Port on a Linux SocketCAN interface (CAN_RAW socket). The only code of the
// project that includes Linux CAN headers, and it does so in its .cpp only: this header
// is plain C++ so that users (and the host unit tests) do not see <linux/can.h>.
//
// Semantics, against the port contract (port.hpp) and the in-process bus:
//  - send() is one non-blocking sendmsg(); a full transmit path (ENOBUFS from the
//    device queue, EAGAIN from the socket send buffer) is kQueueFull, never retried or
//    waited on; ENETDOWN (interface down) is kBusOff: the controller takes no part in bus
//    activity, as a bus-off node. Every refusal counts as tx_dropped.
//  - poll() drains the socket without blocking, oldest first; wait() / poll_wait() add
//    a timeout (ppoll). Error frames (CAN_RAW_ERR_FILTER) are consumed by poll(), not
//    returned: they set bus_state() and the error statistics.
//  - acceptance filters go to the kernel (CAN_RAW_FILTER), which drops rejected frames
//    before the socket sees them: counters().filtered stays 0 here (the in-process bus
//    counts them; the kernel gives no count).
//  - rx_overflow: frames the kernel dropped because this socket's receive buffer was
//    full (SO_RXQ_OVFL; learnt with the next frame that does arrive), plus one per
//    controller receive-FIFO overflow error frame.
//  - timestamp_ns: the kernel's receive stamp (SO_TIMESTAMPING, software), CLOCK_REALTIME
//    in ns; 0 when timestamps are off.
//  - send() and poll() do not allocate (fixed buffers on the stack), no exceptions.
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/can/port.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::can {

struct SocketCanOptions {
  // Receive and send CAN FD frames (CAN_RAW_FD_FRAMES) when the interface's MTU allows
  // them (72); on a classic interface (MTU 16) the port opens classic-only.
  bool fd{true};
  // Kernel receive stamps into Frame::timestamp_ns.
  bool timestamps{true};
  // Subscribe to the controller's error frames (state changes, bus-off, restarts).
  bool error_frames{true};
  // SO_RCVBUF / SO_SNDBUF in bytes (the kernel doubles the value); 0 = kernel default.
  int receive_buffer_bytes{0};
  int send_buffer_bytes{0};
};

// What the error frames said, beyond bus_state() (cumulative since open()).
struct SocketCanErrorStats {
  std::uint32_t error_frames{0};            // error frames received
  std::uint32_t bus_off{0};                 // CAN_ERR_BUSOFF
  std::uint32_t restarts{0};                // CAN_ERR_RESTARTED (controller left bus-off)
  std::uint32_t controller_rx_overflow{0};  // controller FIFO lost received frames
  std::uint32_t controller_tx_overflow{0};  // controller FIFO lost frames to send
  std::uint32_t tx_timeouts{0};             // CAN_ERR_TX_TIMEOUT (driver)
  std::uint32_t no_ack{0};                  // CAN_ERR_ACK: sent with nobody acknowledging
  std::uint32_t queue_full{0};              // send() refusals with ENOBUFS / EAGAIN
  std::uint8_t tx_error_counter{0};         // TEC / REC of the last CAN_ERR_CNT frame
  std::uint8_t rx_error_counter{0};
  bool warning{false};  // TX/RX warning level (>= 96) reached
};

// Effect of one error frame, decoded without Linux headers (the class bits and data
// layout of linux/can/error.h are part of the kernel ABI). Pure, for the tests.
struct ErrorFrameEffect {
  bool state_changed{false};
  BusState state{BusState::kErrorActive};
  bool warning{false};
  bool warning_cleared{false};
  bool has_counters{false};
  std::uint8_t tx_error_counter{0};
  std::uint8_t rx_error_counter{0};
  bool bus_off{false};
  bool restarted{false};
  bool controller_rx_overflow{false};
  bool controller_tx_overflow{false};
  bool tx_timeout{false};
  bool no_ack{false};
};
// `error_class` = can_id & CAN_ERR_MASK of the error frame, `data` its 8 data bytes.
[[nodiscard]] ErrorFrameEffect decode_error_frame(std::uint32_t error_class,
                                                  std::span<const std::uint8_t, 8> data) noexcept;

// Status of a failed sendmsg() on a CAN_RAW socket by errno (see the semantics above).
[[nodiscard]] Status send_errno_status(int errno_value) noexcept;

class SocketCanPort final : public Port {
 public:
  SocketCanPort() noexcept = default;
  ~SocketCanPort();
  SocketCanPort(const SocketCanPort&) = delete;  // owns a descriptor
  SocketCanPort& operator=(const SocketCanPort&) = delete;

  // Opens a CAN_RAW socket bound to `interface_name` (e.g. "vcan0"), non-blocking, with
  // accept-all filters. kUnsupported when the kernel has no CAN (AF_CAN) or refuses an
  // option; kInvalidArgument for a name that is empty, too long or not a CAN
  // interface; kBusy when already open. last_errno() tells the system's reason.
  [[nodiscard]] Status open(const char* interface_name,
                            const SocketCanOptions& options = {}) noexcept;
  // kOk, or kInvalidArgument when not open. Counters, state and filters are kept; open()
  // resets the first two.
  [[nodiscard]] Status close() noexcept;

  [[nodiscard]] Status send(const Frame& frame) noexcept override;
  [[nodiscard]] std::size_t poll(std::span<Frame> out) noexcept override;
  // Also on a closed port: the filters are kept and applied by open(). kUnsupported when
  // the kernel refuses them (filters unchanged).
  [[nodiscard]] Status set_filters(std::span<const Filter> filters) noexcept override;
  [[nodiscard]] Counters counters() const noexcept override { return counters_; }
  [[nodiscard]] BusState bus_state() const noexcept override { return state_; }

  // Waits up to `timeout` until the socket has something to read (a frame or an error
  // frame). true when readable; false on timeout, on a socket error (interface down or
  // removed: last_errno(), cleared by the call) and on a closed port.
  [[nodiscard]] bool wait(std::chrono::nanoseconds timeout) noexcept;
  // poll(), waiting up to `timeout` for the first data frame: error frames alone do not
  // end the wait. Returns how many frames were stored (0 on timeout).
  [[nodiscard]] std::size_t poll_wait(std::span<Frame> out,
                                      std::chrono::nanoseconds timeout) noexcept;

  [[nodiscard]] bool is_open() const noexcept { return fd_ >= 0; }
  [[nodiscard]] bool fd_enabled() const noexcept { return fd_frames_; }
  [[nodiscard]] int native_handle() const noexcept { return fd_; }  // for an event loop
  [[nodiscard]] int last_errno() const noexcept { return last_errno_; }
  [[nodiscard]] const SocketCanErrorStats& error_stats() const noexcept { return errors_; }

 private:
  void apply_error_frame(std::uint32_t error_class, std::span<const std::uint8_t, 8> data) noexcept;
  [[nodiscard]] Status fail(Status s, int err) noexcept;

  int fd_{-1};
  bool fd_frames_{false};
  bool timestamps_{false};
  int last_errno_{0};
  std::uint32_t socket_drops_{0};              // last SO_RXQ_OVFL value (cumulative for the socket)
  std::array<Filter, kMaxFilters> filters_{};  // kept while closed, applied by open()
  std::size_t filter_count_{0};
  Counters counters_{};
  SocketCanErrorStats errors_{};
  BusState state_{BusState::kErrorActive};
};

}  // namespace lwrctl::hal::can
