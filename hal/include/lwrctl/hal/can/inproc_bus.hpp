#pragma once
// In-process CAN bus: several ports on one simulated bus, fixed capacity, no heap, no
// clock (time is the argument of deliver()), usable on the board as well as on the host.
//
// Semantics (what a real bus guarantees, minus arbitration timing):
//  - every attached port sees every other port's frames, in send order, never its own
//    (a CAN controller does not receive its own frames unless loopback is enabled);
//  - send() only queues; frames reach the receive queues in deliver(now_ns), which
//    stamps them with now_ns;
//  - a bus-off port neither sends nor receives (ISO 11898-1 §12.1.4.2: a bus-off node
//    takes no part in bus activity).
// Optional fault injection (FaultRule) for the tests of the CANopen layer: drop, delay
// by k deliver() calls or by time, corrupt a byte of the n-th frame of an id, duplicate,
// reorder (swap with the next frame), bus-off of the sender.
#include <array>
#include <cstddef>
#include <cstdint>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/can/port.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::can {

inline constexpr std::size_t kInprocMaxPorts = 8;
inline constexpr std::size_t kInprocRxDepth = 64;       // per port
inline constexpr std::size_t kInprocPendingDepth = 64;  // frames sent, not yet delivered
inline constexpr std::size_t kInprocMaxFaults = 8;

enum class FaultKind : std::uint8_t {
  kNone,
  kDrop,             // the frame never reaches anyone (sender sees kOk, as after a lost ACK-free echo)
  kDelayDeliveries,  // held back for `deliveries` deliver() calls
  kDelayTime,        // held back until deliver(now) with now >= bus time at send + delay_ns
  kCorrupt,          // data[byte_index] ^= xor_mask (no effect when byte_index >= len)
  kDuplicate,        // delivered twice in a row
  kReorder,          // delivered right after the next frame sent after it
  kBusOff,           // the sender goes bus-off; this frame is refused with kBusOff
};

struct FaultRule {
  FaultKind kind{FaultKind::kNone};
  std::uint32_t id{0};          // identifier to match ...
  bool extended{false};         // ... with this IDE flag
  std::uint32_t nth{0};         // 1 = first matching frame after add_fault(), ...; 0 = every one
  std::uint32_t deliveries{0};  // kDelayDeliveries
  std::uint64_t delay_ns{0};    // kDelayTime
  std::uint8_t byte_index{0};   // kCorrupt
  std::uint8_t xor_mask{0xFF};  // kCorrupt
};

// Sees every frame the bus delivers (after fault injection), e.g. to write a candump
// log. Called from deliver(); must not call back into the bus.
class FrameMonitor {
 public:
  virtual void on_delivered(const Frame& frame, std::size_t sender_port) noexcept = 0;

 protected:
  ~FrameMonitor() = default;
};

class InprocBus;

class InprocPort final : public Port {
 public:
  [[nodiscard]] Status send(const Frame& frame) noexcept override;
  [[nodiscard]] std::size_t poll(std::span<Frame> out) noexcept override;
  [[nodiscard]] Status set_filters(std::span<const Filter> filters) noexcept override;
  [[nodiscard]] Counters counters() const noexcept override { return counters_; }
  [[nodiscard]] BusState bus_state() const noexcept override { return state_; }

  // Fault injection / recovery (a bus-off node recovers after 128 x 11 recessive bits,
  // ISO 11898-1 §12.1.4.2; here the test or the board code decides when).
  void set_bus_state(BusState s) noexcept { state_ = s; }
  [[nodiscard]] std::size_t index() const noexcept { return index_; }
  [[nodiscard]] std::size_t rx_pending() const noexcept { return rx_count_; }

 private:
  friend class InprocBus;
  void offer(const Frame& frame) noexcept;

  InprocBus* bus_{nullptr};
  std::size_t index_{0};
  std::array<Frame, kInprocRxDepth> rx_{};
  std::size_t rx_head_{0};
  std::size_t rx_count_{0};
  std::array<Filter, kMaxFilters> filters_{};
  std::size_t filter_count_{0};
  Counters counters_{};
  BusState state_{BusState::kErrorActive};
};

class InprocBus {
 public:
  InprocBus() noexcept;
  InprocBus(const InprocBus&) = delete;  // ports point at their bus
  InprocBus& operator=(const InprocBus&) = delete;

  // Next free port, or nullptr when all kInprocMaxPorts are attached.
  [[nodiscard]] InprocPort* attach() noexcept;
  // Delivers every due pending frame to every other attached port, in send order,
  // stamped with now_ns. Returns the number of frames delivered (duplicates count twice).
  std::size_t deliver(std::uint64_t now_ns) noexcept;

  [[nodiscard]] Status add_fault(const FaultRule& rule) noexcept;  // kNoSpace when full
  void clear_faults() noexcept;
  void set_monitor(FrameMonitor* monitor) noexcept { monitor_ = monitor; }

  [[nodiscard]] std::size_t pending() const noexcept { return pending_count_ + (held_valid_ ? 1u : 0u); }
  [[nodiscard]] std::size_t attached() const noexcept { return attached_; }
  [[nodiscard]] std::uint32_t faults_applied() const noexcept { return faults_applied_; }
  [[nodiscard]] std::uint64_t now_ns() const noexcept { return now_ns_; }

 private:
  friend class InprocPort;
  struct Pending {
    Frame frame{};
    std::size_t sender{0};
    std::uint32_t deliveries_left{0};
    std::uint64_t due_ns{0};
    bool hold_for_next{false};
  };
  struct Rule {
    FaultRule rule{};
    std::uint32_t seen{0};
  };

  [[nodiscard]] Status enqueue(std::size_t sender, const Frame& frame) noexcept;
  // enqueue() without fault rules (rule_count_ == 0): straight into the queue.
  [[nodiscard]] Status enqueue_plain(std::size_t sender, const Frame& frame) noexcept {
    if (pending_count_ == kInprocPendingDepth) return Status::kQueueFull;
    Pending& q = pending_[pending_count_++];
    q.frame = frame;
    q.frame.timestamp_ns = 0;
    q.sender = sender;
    q.deliveries_left = 0;
    q.due_ns = 0;
    q.hold_for_next = false;
    return Status::kOk;
  }
  [[nodiscard]] bool push_pending(const Pending& p) noexcept;
  void broadcast(const Pending& p) noexcept;

  std::array<InprocPort, kInprocMaxPorts> ports_{};
  std::size_t attached_{0};
  std::array<Pending, kInprocPendingDepth> pending_{};  // in send order, [0, pending_count_)
  std::size_t pending_count_{0};
  Pending held_{};  // kReorder: waits for the next delivered frame
  bool held_valid_{false};
  std::array<Rule, kInprocMaxFaults> rules_{};
  std::size_t rule_count_{0};
  std::uint32_t faults_applied_{0};
  std::uint64_t now_ns_{0};  // time of the last deliver()
  FrameMonitor* monitor_{nullptr};
};

}  // namespace lwrctl::hal::can
