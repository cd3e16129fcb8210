#include "lwrctl/hal/cia301/nmt.hpp"

#include "lwrctl/hal/cia301/cob_id.hpp"

namespace lwrctl::hal::cia301 {

namespace {
constexpr std::uint8_t kNmtLength = 2;        // §7.2.8.3.1: command specifier + node-ID
constexpr std::uint8_t kHeartbeatLength = 1;  // §7.2.8.3.2.1: the state byte

// A classic 11-bit data frame (what every CiA 301 pre-defined COB is).
bool is_plain(const can::Frame& f) noexcept { return !f.extended() && !f.rtr() && !f.fd(); }

Status check_length(const can::Frame& f, std::uint8_t expected) noexcept {
  if (f.len < expected) return Status::kTooShort;
  if (f.len > expected) return Status::kTooLong;
  return Status::kOk;
}
}  // namespace

bool is_nmt_command(std::uint8_t cs) noexcept {
  switch (static_cast<NmtCommand>(cs)) {
    case NmtCommand::kStart:
    case NmtCommand::kStop:
    case NmtCommand::kEnterPreOperational:
    case NmtCommand::kResetNode:
    case NmtCommand::kResetCommunication: return true;
  }
  return false;
}

Status encode_nmt(NmtCommand cmd, std::uint8_t node, can::Frame& out) noexcept {
  out = can::Frame{};
  if (!is_nmt_command(static_cast<std::uint8_t>(cmd))) return Status::kBadCommand;
  if (node != 0 && !is_valid_node_id(node)) return Status::kInvalidArgument;  // 0 = all nodes
  out.id = cob::kNmt;
  out.len = kNmtLength;
  out.data[0] = static_cast<std::uint8_t>(cmd);
  out.data[1] = node;
  return Status::kOk;
}

Status decode_nmt(const can::Frame& f, NmtCommand& cmd, std::uint8_t& node) noexcept {
  if (f.id != cob::kNmt || !is_plain(f)) return Status::kWrongCobId;
  if (const Status s = check_length(f, kNmtLength); s != Status::kOk) return s;
  if (!is_nmt_command(f.data[0])) return Status::kBadCommand;
  if (f.data[1] > kMaxNodeId) return Status::kInvalidArgument;
  cmd = static_cast<NmtCommand>(f.data[0]);
  node = f.data[1];
  return Status::kOk;
}

bool is_nmt_state(std::uint8_t b) noexcept {
  switch (static_cast<NmtState>(b)) {
    case NmtState::kBootUp:
    case NmtState::kStopped:
    case NmtState::kOperational:
    case NmtState::kPreOperational: return true;
  }
  return false;
}

const char* to_string(NmtState s) noexcept {
  switch (s) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
  }
  return "unknown NMT state";
}

Status encode_heartbeat(std::uint8_t node, NmtState state, can::Frame& out) noexcept {
  out = can::Frame{};
  if (!is_valid_node_id(node)) return Status::kInvalidArgument;
  if (!is_nmt_state(static_cast<std::uint8_t>(state))) return Status::kBadValue;
  out.id = cob::kHeartbeatBase + node;
  out.len = kHeartbeatLength;
  out.data[0] = static_cast<std::uint8_t>(state);
  return Status::kOk;
}

Status decode_heartbeat(const can::Frame& f, std::uint8_t& node, NmtState& state) noexcept {
  if (!is_plain(f) || f.id < cob::kHeartbeatBase + kMinNodeId || f.id > cob::kHeartbeatBase + kMaxNodeId) {
    return Status::kWrongCobId;
  }
  if (const Status s = check_length(f, kHeartbeatLength); s != Status::kOk) return s;
  if (!is_nmt_state(f.data[0])) return Status::kBadValue;
  node = static_cast<std::uint8_t>(f.id - cob::kHeartbeatBase);
  state = static_cast<NmtState>(f.data[0]);
  return Status::kOk;
}

// ------------------------------------------------------------------ consumer
Status HeartbeatConsumer::configure(std::uint8_t node, std::uint64_t timeout_ns) noexcept {
  if (!is_valid_node_id(node)) return Status::kInvalidArgument;
  HeartbeatEntry* slot = nullptr;
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].node == node) slot = &entries_[i];
  }
  if (slot == nullptr) {
    if (count_ == kMaxHeartbeatNodes) return Status::kNoSpace;
    slot = &entries_[count_++];
  }
  deadline_valid_ = false;
  *slot = HeartbeatEntry{};
  slot->node = node;
  slot->timeout_ns = timeout_ns;
  // §7.5.2.9 (0x1016): heartbeat time 0 = not used.
  slot->status = timeout_ns == 0 ? HeartbeatStatus::kUnconfigured : HeartbeatStatus::kWaiting;
  return Status::kOk;
}

Status HeartbeatConsumer::on_frame(const can::Frame& f, std::uint64_t now_ns) noexcept {
  if (is_plain(f) && (f.id & ~static_cast<std::uint32_t>(kNodeIdMask)) != cob::kHeartbeatBase) {
    return Status::kWrongCobId;  // some other COB: not ours, not an error
  }
  std::uint8_t node = 0;
  NmtState state{};
  const Status s = decode_heartbeat(f, node, state);
  if (s != Status::kOk) {
    if (s != Status::kWrongCobId) ++rejected_;
    return s;
  }
  for (std::size_t i = 0; i < count_; ++i) {
    HeartbeatEntry& e = entries_[i];
    if (e.node != node || e.timeout_ns == 0) continue;
    deadline_valid_ = false;
    e.last_ns = now_ns;
    e.state = state;
    if (state == NmtState::kBootUp) {
      // A boot-up message is not a heartbeat: the node's heartbeat time (0x1017) may
      // not be configured yet, so monitoring starts with its next heartbeat.
      ++e.boot_ups;
      e.status = HeartbeatStatus::kWaiting;
    } else {
      e.status = HeartbeatStatus::kAlive;
    }
    return Status::kOk;
  }
  return Status::kWrongCobId;
}

std::size_t HeartbeatConsumer::check(std::uint64_t now_ns) noexcept {
  // now <= every alive entry's last + timeout: nobody times out (the scan's condition
  // below is now > last + timeout).
  if (deadline_valid_ && now_ns <= next_deadline_) return 0;
  std::size_t n = 0;
  std::uint64_t next = UINT64_MAX;
  for (std::size_t i = 0; i < count_; ++i) {
    HeartbeatEntry& e = entries_[i];
    // now < last (time given out of order) counts as elapsed 0, never as a huge wrap.
    if (e.status == HeartbeatStatus::kAlive && now_ns > e.last_ns && now_ns - e.last_ns > e.timeout_ns) {
      e.status = HeartbeatStatus::kTimedOut;
      ++e.timeouts;
      ++n;
    }
    if (e.status == HeartbeatStatus::kAlive) {
      const std::uint64_t due =
          e.timeout_ns > UINT64_MAX - e.last_ns ? UINT64_MAX : e.last_ns + e.timeout_ns;
      if (due < next) next = due;
    }
  }
  next_deadline_ = next;
  deadline_valid_ = true;
  return n;
}

const HeartbeatEntry* HeartbeatConsumer::find(std::uint8_t node) const noexcept {
  return at(index_of(node));
}

std::size_t HeartbeatConsumer::index_of(std::uint8_t node) const noexcept {
  for (std::size_t i = 0; i < count_; ++i) {
    if (entries_[i].node == node) return i;
  }
  return kMaxHeartbeatNodes;
}

}  // namespace lwrctl::hal::cia301
