// CiA 301 NMT module control, boot-up / heartbeat decoding and consumer, SYNC.
#include <gtest/gtest.h>

#include <cstdint>

#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/sync.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::cia301;
using lwrctl::hal::can::Frame;

namespace {
Frame plain(std::uint32_t id, std::initializer_list<std::uint8_t> b) {
  Frame f{};
  f.id = id;
  for (std::uint8_t x : b) f.data[f.len++] = x;
  return f;
}
}  // namespace

TEST(Nmt, CommandEncodingsPerCiA301) {
  struct Row {
    NmtCommand cmd;
    std::uint8_t cs;
  };
  const Row rows[] = {{NmtCommand::kStart, 0x01},
                      {NmtCommand::kStop, 0x02},
                      {NmtCommand::kEnterPreOperational, 0x80},
                      {NmtCommand::kResetNode, 0x81},
                      {NmtCommand::kResetCommunication, 0x82}};
  for (const Row& r : rows) {
    for (std::uint8_t node : {std::uint8_t{0}, std::uint8_t{1}, std::uint8_t{127}}) {
      Frame f{};
      ASSERT_EQ(encode_nmt(r.cmd, node, f), Status::kOk);
      EXPECT_EQ(f.id, 0x000u);
      EXPECT_EQ(f.len, 2);
      EXPECT_EQ(f.data[0], r.cs);
      EXPECT_EQ(f.data[1], node);
      NmtCommand c{};
      std::uint8_t n = 0xFF;
      ASSERT_EQ(decode_nmt(f, c, n), Status::kOk);
      EXPECT_EQ(c, r.cmd);
      EXPECT_EQ(n, node);
    }
  }
  Frame f{};
  EXPECT_EQ(encode_nmt(NmtCommand::kStart, 128, f), Status::kInvalidArgument);
  EXPECT_EQ(encode_nmt(static_cast<NmtCommand>(0x03), 1, f), Status::kBadCommand);
}

TEST(Nmt, EveryCommandByteClassified) {
  int valid = 0;
  for (int cs = 0; cs < 256; ++cs) {
    NmtCommand c{};
    std::uint8_t n = 0;
    const Status s = decode_nmt(plain(0x000, {static_cast<std::uint8_t>(cs), 5}), c, n);
    if (s == Status::kOk) ++valid;
    else EXPECT_EQ(s, Status::kBadCommand) << cs;
  }
  EXPECT_EQ(valid, 5);
}

TEST(Nmt, MalformedFrames) {
  NmtCommand c{};
  std::uint8_t n = 0;
  EXPECT_EQ(decode_nmt(plain(0x000, {0x01}), c, n), Status::kTooShort);
  EXPECT_EQ(decode_nmt(plain(0x000, {0x01, 0x01, 0x00}), c, n), Status::kTooLong);
  EXPECT_EQ(decode_nmt(plain(0x001, {0x01, 0x01}), c, n), Status::kWrongCobId);
  EXPECT_EQ(decode_nmt(plain(0x000, {0x01, 0x80}), c, n), Status::kInvalidArgument);
  Frame ext = plain(0x000, {0x01, 0x01});
  ext.flags = can::flag::kExtended;
  EXPECT_EQ(decode_nmt(ext, c, n), Status::kWrongCobId);
}

TEST(Heartbeat, EveryStateByteAndEveryCobId) {
  int valid = 0;
  for (int b = 0; b < 256; ++b) {
    std::uint8_t node = 0;
    NmtState st{};
    const Status s = decode_heartbeat(plain(0x705, {static_cast<std::uint8_t>(b)}), node, st);
    if (s == Status::kOk) {
      ++valid;
      EXPECT_EQ(node, 5);
      EXPECT_EQ(static_cast<int>(st), b);
    } else {
      EXPECT_EQ(s, Status::kBadValue);
    }
  }
  EXPECT_EQ(valid, 4);  // 0x00 boot-up, 0x04 stopped, 0x05 operational, 0x7F pre-operational
  int accepted = 0;
  for (std::uint32_t id = 0; id <= 0x7FF; ++id) {
    std::uint8_t node = 0;
    NmtState st{};
    if (decode_heartbeat(plain(id, {0x05}), node, st) == Status::kOk) {
      ++accepted;
      EXPECT_EQ(id, 0x700u + node);
    }
  }
  EXPECT_EQ(accepted, 127);
  std::uint8_t node = 0;
  NmtState st{};
  EXPECT_EQ(decode_heartbeat(plain(0x705, {}), node, st), Status::kTooShort);
  EXPECT_EQ(decode_heartbeat(plain(0x705, {5, 0}), node, st), Status::kTooLong);
  EXPECT_STREQ(to_string(NmtState::kPreOperational), "pre-operational");
  Frame f{};
  ASSERT_EQ(encode_heartbeat(3, NmtState::kOperational, f), Status::kOk);
  EXPECT_EQ(f.id, 0x703u);
  EXPECT_EQ(f.data[0], 0x05);
  EXPECT_EQ(encode_heartbeat(0, NmtState::kOperational, f), Status::kInvalidArgument);
}

TEST(HeartbeatConsumer, TimeoutsWithTimeAsInput) {
  HeartbeatConsumer hc;
  constexpr std::uint64_t kMs = 1000000;
  ASSERT_EQ(hc.configure(1, 100 * kMs), Status::kOk);
  ASSERT_EQ(hc.configure(2, 100 * kMs), Status::kOk);
  EXPECT_EQ(hc.configure(0, 100 * kMs), Status::kInvalidArgument);
  EXPECT_EQ(hc.check(10'000 * kMs), 0u);  // not monitored before the first heartbeat
  EXPECT_EQ(hc.find(1)->status, HeartbeatStatus::kWaiting);
  ASSERT_EQ(hc.on_frame(plain(0x701, {0x00}), 0), Status::kOk);  // boot-up
  EXPECT_EQ(hc.find(1)->boot_ups, 1u);
  ASSERT_EQ(hc.on_frame(plain(0x701, {0x7F}), 50 * kMs), Status::kOk);
  EXPECT_EQ(hc.find(1)->state, NmtState::kPreOperational);
  EXPECT_EQ(hc.on_frame(plain(0x703, {0x05}), 50 * kMs), Status::kWrongCobId);  // not monitored
  EXPECT_EQ(hc.on_frame(plain(0x181, {0x05}), 50 * kMs), Status::kWrongCobId);
  EXPECT_EQ(hc.on_frame(plain(0x701, {0x06}), 50 * kMs), Status::kBadValue);
  EXPECT_EQ(hc.rejected(), 1u);
  EXPECT_EQ(hc.check(150 * kMs), 0u);  // exactly the timeout: still alive
  EXPECT_EQ(hc.check(150 * kMs + 1), 1u);
  EXPECT_EQ(hc.find(1)->status, HeartbeatStatus::kTimedOut);
  EXPECT_EQ(hc.check(500 * kMs), 0u);  // reported once
  ASSERT_EQ(hc.on_frame(plain(0x701, {0x05}), 600 * kMs), Status::kOk);
  EXPECT_EQ(hc.find(1)->status, HeartbeatStatus::kAlive);
  EXPECT_EQ(hc.check(10 * kMs), 0u);  // time given out of order: no false timeout
  EXPECT_EQ(hc.find(1)->timeouts, 1u);
  EXPECT_EQ(hc.find(9), nullptr);
}

TEST(HeartbeatConsumer, SlotsAreBoundedAndZeroTimeoutDisables) {
  HeartbeatConsumer hc;
  for (std::uint8_t n = 1; n <= kMaxHeartbeatNodes; ++n) ASSERT_EQ(hc.configure(n, 1), Status::kOk);
  EXPECT_EQ(hc.configure(100, 1), Status::kNoSpace);
  ASSERT_EQ(hc.configure(1, 0), Status::kOk);  // re-configure: disable
  EXPECT_EQ(hc.on_frame(plain(0x701, {0x05}), 0), Status::kWrongCobId);
  EXPECT_EQ(hc.check(1000), 0u);
}

TEST(Sync, CounterStartsAtOneAndWraps) {
  Frame f{};
  // deterministic schedule check
  SyncProducer s2;
  ASSERT_EQ(s2.configure(1000, 3, 500), Status::kOk);
  EXPECT_FALSE(s2.poll(499, f));
  const std::uint8_t seq[] = {1, 2, 3, 1, 2, 3, 1};
  std::uint64_t t = 500;
  for (std::uint8_t c : seq) {
    ASSERT_TRUE(s2.poll(t, f));
    EXPECT_EQ(f.id, 0x080u);
    ASSERT_EQ(f.len, 1);
    EXPECT_EQ(f.data[0], c);
    EXPECT_FALSE(s2.poll(t + 999, f));
    t += 1000;
  }
  EXPECT_EQ(s2.missed(), 0u);
}

TEST(Sync, NoCounterLateAndBadConfig) {
  SyncProducer sp;
  Frame f{};
  EXPECT_FALSE(sp.poll(0, f));  // unconfigured: disabled
  EXPECT_EQ(sp.configure(0, 0, 0), Status::kInvalidArgument);
  EXPECT_EQ(sp.configure(1000, 1, 0), Status::kInvalidArgument);
  EXPECT_EQ(sp.configure(1000, 241, 0), Status::kInvalidArgument);
  EXPECT_FALSE(sp.enabled());
  ASSERT_EQ(sp.configure(1000, 240, 0), Status::kOk);
  ASSERT_EQ(sp.configure(1000, 0, 0), Status::kOk);
  ASSERT_TRUE(sp.poll(0, f));
  EXPECT_EQ(f.len, 0);
  ASSERT_TRUE(sp.poll(3500, f));  // periods at 1000, 2000, 3000 missed -> one SYNC
  EXPECT_EQ(sp.missed(), 2u);
  EXPECT_FALSE(sp.poll(3999, f));
  EXPECT_TRUE(sp.poll(4000, f));
}

TEST(Sync, CounterWrapsAt240) {
  SyncProducer sp;
  ASSERT_EQ(sp.configure(1, 240, 0), Status::kOk);
  Frame f{};
  for (std::uint64_t t = 0; t < 480; ++t) {
    ASSERT_TRUE(sp.poll(t, f));
    EXPECT_EQ(f.data[0], static_cast<std::uint8_t>(t % 240 + 1));
  }
}

TEST(Sync, Decode) {
  std::uint8_t c = 9;
  EXPECT_EQ(decode_sync(plain(0x080, {}), c), Status::kOk);
  EXPECT_EQ(c, 0);
  EXPECT_EQ(decode_sync(plain(0x080, {7}), c), Status::kOk);
  EXPECT_EQ(c, 7);
  EXPECT_EQ(decode_sync(plain(0x080, {0}), c), Status::kBadValue);
  EXPECT_EQ(decode_sync(plain(0x080, {241}), c), Status::kBadValue);
  EXPECT_EQ(decode_sync(plain(0x080, {1, 2}), c), Status::kTooLong);
  EXPECT_EQ(decode_sync(plain(0x081, {}), c), Status::kWrongCobId);
}
