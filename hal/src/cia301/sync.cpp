#include "lwrctl/hal/cia301/sync.hpp"

#include "lwrctl/hal/cia301/cob_id.hpp"

namespace lwrctl::hal::cia301 {

Status SyncProducer::configure(std::uint64_t period_ns, std::uint8_t counter_overflow, std::uint64_t start_ns,
                               PdoFormat format) noexcept {
  period_ns_ = 0;
  const bool counter_ok = counter_overflow == 0 || (counter_overflow >= kSyncCounterMin && counter_overflow <= kSyncCounterMax);
  if (period_ns == 0 || !counter_ok) return Status::kInvalidArgument;
  period_ns_ = period_ns;
  overflow_ = counter_overflow;
  counter_ = 1;  // §7.2.5.2.1: the counter starts at 1 after configuration
  next_ns_ = start_ns;
  missed_ = 0;
  flags_ = format == PdoFormat::kFdBrs ? static_cast<std::uint8_t>(can::flag::kFd | can::flag::kBrs) : std::uint8_t{0};
  return Status::kOk;
}

bool SyncProducer::poll(std::uint64_t now_ns, can::Frame& out) noexcept {
  if (period_ns_ == 0 || now_ns < next_ns_) return false;
  out = can::Frame{};
  out.id = cob::kSync;
  out.flags = flags_;
  if (overflow_ != 0) {
    out.len = 1;
    out.data[0] = counter_;
    counter_ = counter_ >= overflow_ ? std::uint8_t{1} : static_cast<std::uint8_t>(counter_ + 1);
  }
  const std::uint64_t late_periods = (now_ns - next_ns_) / period_ns_;
  missed_ += static_cast<std::uint32_t>(late_periods > UINT32_MAX ? UINT32_MAX : late_periods);
  next_ns_ += (late_periods + 1) * period_ns_;
  return true;
}

Status decode_sync(const can::Frame& f, std::uint8_t& counter, PdoFormat format) noexcept {
  counter = 0;
  if (f.id != cob::kSync || f.extended() || f.rtr() || f.fd() != (format == PdoFormat::kFdBrs)) return Status::kWrongCobId;
  if (f.len > 1) return Status::kTooLong;
  if (f.len == 1) {
    if (f.data[0] == 0 || f.data[0] > kSyncCounterMax) return Status::kBadValue;
    counter = f.data[0];
  }
  return Status::kOk;
}

}  // namespace lwrctl::hal::cia301
