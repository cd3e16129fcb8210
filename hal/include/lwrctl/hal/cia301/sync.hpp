#pragma once
// CiA 301 v4.2.0 §7.2.5 SYNC: producer with communication cycle period (object 0x1006)
// and the optional counter (object 0x1019, synchronous counter overflow value): 0 = no
// counter (0-byte frame); 2..240 = 1-byte counter that starts at 1, increments with each
// SYNC and wraps from the overflow value back to 1 (§7.2.5.2.1); 1 and 241..255 reserved.
#include <cstdint>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/status.hpp"

namespace lwrctl::hal::cia301 {

inline constexpr std::uint8_t kSyncCounterMin = 2;
inline constexpr std::uint8_t kSyncCounterMax = 240;

class SyncProducer {
 public:
  // period 0 or a reserved overflow value -> kInvalidArgument (producer disabled).
  // The first SYNC is due at start_ns. `format`: the SYNC goes in the frame format of
  // the PDOs it triggers (an FD bus: FDF + BRS).
  [[nodiscard]] Status configure(std::uint64_t period_ns, std::uint8_t counter_overflow, std::uint64_t start_ns,
                                 PdoFormat format = PdoFormat::kClassic) noexcept;
  // true and `out` filled when a SYNC is due at now_ns. When several periods were missed
  // only one SYNC is sent and the schedule skips ahead (a late SYNC is not made up for:
  // the period defines the cycle, not a count). `missed` counts the skipped periods.
  [[nodiscard]] bool poll(std::uint64_t now_ns, can::Frame& out) noexcept;
  [[nodiscard]] std::uint32_t missed() const noexcept { return missed_; }
  [[nodiscard]] bool enabled() const noexcept { return period_ns_ != 0; }
  // When the next SYNC is due (a cycle-driven master polls at max(now, next_due())).
  [[nodiscard]] std::uint64_t next_due() const noexcept { return next_ns_; }

 private:
  std::uint64_t period_ns_{0};
  std::uint64_t next_ns_{0};
  std::uint8_t overflow_{0};
  std::uint8_t counter_{1};
  std::uint32_t missed_{0};
  std::uint8_t flags_{0};
};

// Consumer side (emulated drive): counter = 0 when the SYNC has no counter byte.
// kWrongCobId (also a frame format other than `format`), kTooLong (more than 1 byte),
// kBadValue (counter 0 or > 240).
[[nodiscard]] Status decode_sync(const can::Frame& f, std::uint8_t& counter,
                                 PdoFormat format = PdoFormat::kClassic) noexcept;

}  // namespace lwrctl::hal::cia301
