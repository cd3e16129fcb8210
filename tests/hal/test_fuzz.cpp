// Bounded random-frame fuzz over every decoder and consumer of the hal core: seeded,
// fixed count, fast. No crash (ASan/UBSan preset catches out-of-bounds), every result
// is one of the documented statuses, and the counters add up.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>
#include <string_view>

#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sync.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;
using namespace lwrctl::hal::cia301;

namespace {
constexpr int kFrames = 200000;

// Random frames biased towards the CANopen COB-IDs of node 1..8 so the decoders get
// past their COB-ID check often; lengths, flags and bytes arbitrary (also invalid).
Frame random_frame(std::mt19937& rng) {
  Frame f{};
  const auto r = static_cast<std::uint32_t>(rng());
  static constexpr std::uint32_t kBases[] = {0x000, 0x080, 0x180, 0x200, 0x280, 0x580, 0x600, 0x700};
  if ((r & 3u) != 0) {
    f.id = kBases[(r >> 2) % 8] + ((r >> 5) % 9);
  } else {
    f.id = rng() & 0x1FFFFFFFu;
  }
  const auto fl = static_cast<std::uint32_t>(rng());
  f.flags = static_cast<std::uint8_t>((fl & 0x7u) == 0 ? (fl >> 3) & 0xFFu : 0);
  if ((fl & 0x300u) == 0x300u) f.flags |= flag::kExtended;
  f.len = static_cast<std::uint8_t>((fl >> 12) % 4 == 0 ? rng() % 70 : rng() % 9);
  for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
  return f;
}

bool documented_decode_status(Status s) {
  return s == Status::kOk || s == Status::kWrongCobId || s == Status::kTooShort || s == Status::kTooLong ||
         s == Status::kBadCommand || s == Status::kBadValue || s == Status::kInvalidArgument;
}
}  // namespace

TEST(Fuzz, DecodersNeverCrashAndReportDocumentedStatuses) {
  std::mt19937 rng(20261216u);
  HeartbeatConsumer hb;
  for (std::uint8_t n = 1; n <= 8; ++n) ASSERT_EQ(hb.configure(n, 1000), Status::kOk);
  EmcyConsumer emcy;
  SdoClient sdo;
  PdoMapping map{};
  map.entries[0] = {0x6041, 0, 16};
  map.entries[1] = {0x6064, 0, 32};
  map.entries[2] = {0x6077, 0, 16};
  map.count = 3;
  std::uint32_t hb_ok = 0, hb_bad = 0, emcy_ok = 0, emcy_bad = 0, sdo_done = 0, sdo_started = 0;
  for (int i = 0; i < kFrames; ++i) {
    const Frame f = random_frame(rng);
    const auto now = static_cast<std::uint64_t>(i) * 100u;
    NmtCommand cmd{};
    std::uint8_t node = 0;
    ASSERT_TRUE(documented_decode_status(decode_nmt(f, cmd, node)));
    NmtState st{};
    ASSERT_TRUE(documented_decode_status(decode_heartbeat(f, node, st)));
    std::uint8_t counter = 0;
    ASSERT_TRUE(documented_decode_status(decode_sync(f, counter)));
    Emcy e{};
    ASSERT_TRUE(documented_decode_status(decode_emcy(f, e)));
    std::array<std::uint64_t, 3> v{};
    ASSERT_TRUE(documented_decode_status(decode_pdo(map, f.id, f, v)));
    const Status hs = hb.on_frame(f, now);
    if (hs == Status::kOk) ++hb_ok;
    else if (hs != Status::kWrongCobId) ++hb_bad;
    const Status es = emcy.on_frame(f);
    if (es == Status::kOk) ++emcy_ok;
    else if (es != Status::kWrongCobId) ++emcy_bad;
    (void)hb.check(now);
    if (!sdo.busy()) {
      Frame req{};
      ASSERT_EQ(sdo.start_upload(static_cast<std::uint8_t>(1 + rng() % 8), 0x6041, 0, now, 5000, req), Status::kOk);
      ++sdo_started;
    }
    Frame abort{};
    const SdoRx rx = sdo.on_frame(f, abort);
    if (rx != SdoRx::kIgnored) ++sdo_done;
    if (rx == SdoRx::kProtocolError) {
      ASSERT_EQ(abort.data[0], sdo::kAbort);
    }
    if (sdo.check_timeout(now, abort)) ++sdo_done;
    const auto cw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    ASSERT_LE(static_cast<int>(cia402::decode_statusword(cw)), static_cast<int>(cia402::DriveState::kUnknown));
    ASSERT_LE(static_cast<int>(cia402::decode_controlword(cw, f.data[2])), static_cast<int>(cia402::Command::kFaultReset));
    // candump: every valid frame round-trips, every invalid one is refused
    std::array<char, kCandumpLineMax> line{};
    std::size_t n = 0;
    Frame g = f;
    g.timestamp_ns = now * 1000u;
    const Status fs = format_candump(g, "vcan0", line, n);
    ASSERT_EQ(fs == Status::kOk, validate(g) == Status::kOk);
    if (fs == Status::kOk) {
      Frame back{};
      std::string_view iface;
      ASSERT_EQ(parse_candump(std::string_view(line.data(), n), back, iface), Status::kOk);
      ASSERT_TRUE(same_content(g, back));
    } else {
      ASSERT_EQ(fs, Status::kInvalidFrame);
    }
  }
  EXPECT_EQ(hb.rejected(), hb_bad);
  EXPECT_EQ(emcy.rejected(), emcy_bad);
  EXPECT_GT(hb_ok, 0u);
  EXPECT_GT(emcy_ok, 0u);
  EXPECT_GT(hb_bad, 0u);
  // every started transfer ended exactly once, or is the one still running
  EXPECT_EQ(sdo_started, sdo_done + (sdo.busy() ? 1u : 0u));
}

TEST(Fuzz, ParserNeverCrashesOnRandomText) {
  std::mt19937 rng(7u);
  static constexpr char kAlphabet[] = "0123456789ABCDEFabcdefR#(). vcan\n";
  std::array<char, 96> buf{};
  int ok = 0;
  for (int i = 0; i < 50000; ++i) {
    const std::size_t len = rng() % buf.size();
    for (std::size_t k = 0; k < len; ++k) buf[k] = kAlphabet[rng() % (sizeof(kAlphabet) - 1)];
    // half of the lines get a valid prefix so the parser gets deep
    if (i % 2 == 0 && len > 20) {
      const std::string_view prefix = "(1.000000) vcan0 123#";
      for (std::size_t k = 0; k < prefix.size(); ++k) buf[k] = prefix[k];
    }
    Frame f{};
    std::string_view iface;
    const Status s = parse_candump(std::string_view(buf.data(), len), f, iface);
    ASSERT_TRUE(s == Status::kOk || s == Status::kParseError || s == Status::kInvalidFrame);
    if (s == Status::kOk) {
      ++ok;
      ASSERT_EQ(validate(f), Status::kOk);
    }
  }
  EXPECT_GT(ok, 0);
}

TEST(Fuzz, BusCountersAddUp) {
  std::mt19937 rng(99u);
  InprocBus bus;
  std::array<InprocPort*, 4> ports{};
  for (auto& p : ports) p = bus.attach();
  const std::array<Filter, 1> f1 = {{{0x180, 0x780, false}}};
  ASSERT_EQ(ports[3]->set_filters(f1), Status::kOk);
  ASSERT_EQ(bus.add_fault({FaultKind::kDrop, 0x181, false, 0}), Status::kOk);
  ASSERT_EQ(bus.add_fault({FaultKind::kDuplicate, 0x182, false, 0}), Status::kOk);
  std::array<std::uint64_t, 4> sent_ok{}, sent_bad{};
  std::array<std::uint64_t, 4> polled{};
  std::uint64_t delivered = 0;
  std::array<Frame, 16> out{};
  for (int i = 0; i < 20000; ++i) {
    const std::size_t p = rng() % 4;
    const Frame f = random_frame(rng);
    if (ports[p]->send(f) == Status::kOk) ++sent_ok[p];
    else ++sent_bad[p];
    if (rng() % 4 == 0) delivered += bus.deliver(static_cast<std::uint64_t>(i));
    for (std::size_t k = 0; k < 4; ++k) {
      if (rng() % 8 == 0) polled[k] += ports[k]->poll(out);
    }
  }
  delivered += bus.deliver(1u << 30);
  std::uint64_t offered_total = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    const Counters c = ports[k]->counters();
    EXPECT_EQ(c.tx_frames, sent_ok[k]);
    EXPECT_EQ(c.tx_dropped, sent_bad[k]);
    polled[k] += ports[k]->poll(out);
    while (ports[k]->rx_pending() > 0) polled[k] += ports[k]->poll(out);
    EXPECT_EQ(c.rx_frames, polled[k]);
    offered_total += c.rx_frames + c.rx_overflow + c.filtered;
  }
  // every delivered frame was offered to the 3 other ports (none is bus-off)
  EXPECT_EQ(offered_total, delivered * 3u);
  EXPECT_EQ(bus.pending(), 0u);
}
