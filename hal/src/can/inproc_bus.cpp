#include "lwrctl/hal/can/inproc_bus.hpp"

#include <algorithm>

namespace lwrctl::hal::can {

// ------------------------------------------------------------------ port
Status InprocPort::send(const Frame& frame) noexcept {
  if (bus_ == nullptr) {
    ++counters_.tx_dropped;
    return Status::kInvalidArgument;
  }
  if (state_ == BusState::kBusOff) {
    ++counters_.tx_dropped;
    return Status::kBusOff;
  }
  if (validate(frame) != Status::kOk) {
    ++counters_.tx_dropped;
    return Status::kInvalidFrame;
  }
  const Status s =
      bus_->rule_count_ == 0 ? bus_->enqueue_plain(index_, frame) : bus_->enqueue(index_, frame);
  if (s == Status::kOk) {
    ++counters_.tx_frames;
  } else {
    ++counters_.tx_dropped;
  }
  return s;
}

std::size_t InprocPort::poll(std::span<Frame> out) noexcept {
  // The oldest n frames in order: the ring's part from the head to its end, then its
  // start (two block copies rather than one frame at a time).
  const std::size_t n = std::min(out.size(), rx_count_);
  const std::size_t first = std::min(n, kInprocRxDepth - rx_head_);
  std::copy_n(rx_.begin() + static_cast<std::ptrdiff_t>(rx_head_), first, out.begin());
  std::copy_n(rx_.begin(), n - first, out.begin() + static_cast<std::ptrdiff_t>(first));
  rx_head_ = (rx_head_ + n) % kInprocRxDepth;
  rx_count_ -= n;
  return n;
}

Status InprocPort::set_filters(std::span<const Filter> filters) noexcept {
  if (filters.size() > kMaxFilters) return Status::kNoSpace;
  for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
  filter_count_ = filters.size();
  return Status::kOk;
}

void InprocPort::offer(const Frame& frame) noexcept {
  if (filter_count_ > 0) {
    bool pass = false;
    for (std::size_t i = 0; i < filter_count_ && !pass; ++i) pass = filter_matches(filters_[i], frame);
    if (!pass) {
      ++counters_.filtered;
      return;
    }
  }
  if (rx_count_ == kInprocRxDepth) {
    ++counters_.rx_overflow;  // keep the older frames, as a hardware FIFO does
    return;
  }
  rx_[(rx_head_ + rx_count_) % kInprocRxDepth] = frame;
  ++rx_count_;
  ++counters_.rx_frames;
}

// ------------------------------------------------------------------ bus
InprocBus::InprocBus() noexcept {
  for (std::size_t i = 0; i < kInprocMaxPorts; ++i) ports_[i].index_ = i;
}

InprocPort* InprocBus::attach() noexcept {
  if (attached_ == kInprocMaxPorts) return nullptr;
  InprocPort& p = ports_[attached_++];
  p.bus_ = this;
  return &p;
}

Status InprocBus::add_fault(const FaultRule& rule) noexcept {
  if (rule_count_ == kInprocMaxFaults) return Status::kNoSpace;
  if (rule.kind == FaultKind::kNone) return Status::kInvalidArgument;
  rules_[rule_count_++] = Rule{rule, 0};
  return Status::kOk;
}

void InprocBus::clear_faults() noexcept { rule_count_ = 0; }

bool InprocBus::push_pending(const Pending& p) noexcept {
  if (pending_count_ == kInprocPendingDepth) return false;
  pending_[pending_count_++] = p;
  return true;
}

Status InprocBus::enqueue(std::size_t sender, const Frame& frame) noexcept {
  // No fault injection: the frame goes straight into the queue (what the general path
  // below does with no rule, without its two copies of the pending record).
  if (rule_count_ == 0) return enqueue_plain(sender, frame);
  Pending p{};
  p.frame = frame;
  p.frame.timestamp_ns = 0;
  p.sender = sender;
  bool drop = false;
  bool duplicate = false;
  for (std::size_t r = 0; r < rule_count_; ++r) {
    Rule& rule = rules_[r];
    if (rule.rule.id != frame.id || rule.rule.extended != frame.extended()) continue;
    ++rule.seen;
    if (rule.rule.nth != 0 && rule.seen != rule.rule.nth) continue;
    ++faults_applied_;
    switch (rule.rule.kind) {
      case FaultKind::kDrop: drop = true; break;
      case FaultKind::kDelayDeliveries: p.deliveries_left = rule.rule.deliveries; break;
      case FaultKind::kDelayTime: p.due_ns = now_ns_ + rule.rule.delay_ns; break;
      case FaultKind::kCorrupt:
        if (!p.frame.rtr() && rule.rule.byte_index < p.frame.len) {
          p.frame.data[rule.rule.byte_index] = static_cast<std::uint8_t>(p.frame.data[rule.rule.byte_index] ^ rule.rule.xor_mask);
        }
        break;
      case FaultKind::kDuplicate: duplicate = true; break;
      case FaultKind::kReorder: p.hold_for_next = true; break;
      case FaultKind::kBusOff: ports_[sender].state_ = BusState::kBusOff; return Status::kBusOff;
      case FaultKind::kNone: break;
    }
  }
  if (drop) return Status::kOk;  // lost on the wire: the sender does not know
  if (!push_pending(p)) return Status::kQueueFull;
  if (duplicate) {
    p.hold_for_next = false;
    (void)push_pending(p);  // no room for the copy: the copy is what is lost
  }
  return Status::kOk;
}

void InprocBus::broadcast(const Pending& p) noexcept {
  Frame f = p.frame;
  f.timestamp_ns = now_ns_;
  if (monitor_ != nullptr) monitor_->on_delivered(f, p.sender);
  for (std::size_t i = 0; i < attached_; ++i) {
    if (i == p.sender || ports_[i].state_ == BusState::kBusOff) continue;
    ports_[i].offer(f);
  }
}

std::size_t InprocBus::deliver(std::uint64_t now_ns) noexcept {
  if (now_ns > now_ns_) now_ns_ = now_ns;  // bus time never runs backwards
  std::size_t delivered = 0;
  std::size_t keep = 0;
  const std::size_t count = pending_count_;
  for (std::size_t i = 0; i < count; ++i) {
    Pending& p = pending_[i];
    if (p.deliveries_left > 0) {
      --p.deliveries_left;
      pending_[keep++] = p;
      continue;
    }
    if (p.due_ns > now_ns_) {
      pending_[keep++] = p;
      continue;
    }
    if (p.hold_for_next && !held_valid_) {
      held_ = p;
      held_.hold_for_next = false;
      held_valid_ = true;
      continue;
    }
    broadcast(p);
    ++delivered;
    if (held_valid_) {
      broadcast(held_);
      held_valid_ = false;
      ++delivered;
    }
  }
  pending_count_ = keep;
  return delivered;
}

}  // namespace lwrctl::hal::can
