#pragma once
// The CAN port seam: what the CANopen layer needs from a controller. Implemented by
// the in-process bus (inproc_bus.hpp) and later by SocketCAN (hal/ports/, the only code
// that will include Linux headers). Virtual functions, no RTTI needed.
#include <cstddef>
#include <cstdint>
#include <span>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::can {

// Fault confinement state of the controller (ISO 11898-1 §12: error active while both
// error counters are < 128, error passive from 128, bus-off when TEC > 255).
enum class BusState : std::uint8_t { kErrorActive, kErrorPassive, kBusOff };

// Acceptance filter with SocketCAN's semantics (struct can_filter): a frame passes when
// (frame.id & mask) == (id & mask) and its IDE flag equals `extended`.
struct Filter {
  std::uint32_t id{0};
  std::uint32_t mask{0};
  bool extended{false};
};
inline constexpr std::size_t kMaxFilters = 8;

[[nodiscard]] bool filter_matches(const Filter& f, const Frame& frame) noexcept;

struct Counters {
  std::uint32_t tx_frames{0};    // accepted by send()
  std::uint32_t tx_dropped{0};   // refused by send(): queue full, bus-off or invalid frame
  std::uint32_t rx_frames{0};    // stored for poll()
  std::uint32_t rx_overflow{0};  // arrived with the receive queue full (newest dropped)
  std::uint32_t filtered{0};     // rejected by the acceptance filters
};

class Port {
 public:
  // Non-blocking. kQueueFull when the transmit queue is full, kBusOff when bus-off,
  // kInvalidFrame when the frame does not validate; all three count as tx_dropped.
  [[nodiscard]] virtual Status send(const Frame& frame) noexcept = 0;
  // Moves up to out.size() received frames (oldest first) into `out`; returns how many.
  [[nodiscard]] virtual std::size_t poll(std::span<Frame> out) noexcept = 0;
  // Replaces the acceptance filters (at most kMaxFilters; none = accept everything, as
  // SocketCAN's default). kNoSpace when too many (filters unchanged).
  [[nodiscard]] virtual Status set_filters(std::span<const Filter> filters) noexcept = 0;
  [[nodiscard]] virtual Counters counters() const noexcept = 0;
  [[nodiscard]] virtual BusState bus_state() const noexcept = 0;

 protected:
  // Not deletable through Port: no virtual destructor, so no deleting destructor and
  // no reference to operator delete in the embedded archive.
  ~Port() = default;
};

}  // namespace lwrctl::hal::can
