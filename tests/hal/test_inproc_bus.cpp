// In-process bus: broadcast semantics, order, capacity, filters, counters, bus-off
// and every fault-injection kind.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>

#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;

namespace {
Frame frame(std::uint32_t id, std::uint8_t b0 = 0, std::uint8_t len = 1) {
  Frame f{};
  f.id = id;
  f.len = len;
  f.data[0] = b0;
  return f;
}

struct Bus3 {
  InprocBus bus;
  InprocPort* a = bus.attach();
  InprocPort* b = bus.attach();
  InprocPort* c = bus.attach();
};

std::size_t drain(Port& p, std::array<Frame, 128>& out) { return p.poll(out); }

class LogMonitor final : public FrameMonitor {
 public:
  void on_delivered(const Frame& f, std::size_t) noexcept override {
    std::array<char, kCandumpLineMax> buf{};
    std::size_t n = 0;
    if (format_candump(f, "vcan0", buf, n) == Status::kOk) log.append(buf.data(), n);
  }
  std::string log;
};
}  // namespace

TEST(InprocBus, EveryOtherPortSeesFramesInSendOrderNotItsOwn) {
  Bus3 t;
  ASSERT_NE(t.c, nullptr);
  ASSERT_EQ(t.a->send(frame(0x101, 1)), Status::kOk);
  ASSERT_EQ(t.b->send(frame(0x102, 2)), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x103, 3)), Status::kOk);
  EXPECT_EQ(t.bus.pending(), 3u);
  std::array<Frame, 128> out{};
  EXPECT_EQ(drain(*t.b, out), 0u);  // nothing before deliver()
  EXPECT_EQ(t.bus.deliver(5000), 3u);
  ASSERT_EQ(drain(*t.a, out), 1u);
  EXPECT_EQ(out[0].id, 0x102u);
  EXPECT_EQ(out[0].timestamp_ns, 5000u);
  ASSERT_EQ(drain(*t.b, out), 2u);
  EXPECT_EQ(out[0].id, 0x101u);
  EXPECT_EQ(out[1].id, 0x103u);
  ASSERT_EQ(drain(*t.c, out), 3u);
  EXPECT_EQ(out[0].id, 0x101u);
  EXPECT_EQ(out[1].id, 0x102u);
  EXPECT_EQ(out[2].id, 0x103u);
  EXPECT_EQ(t.a->counters().tx_frames, 2u);
  EXPECT_EQ(t.c->counters().rx_frames, 3u);
}

TEST(InprocBus, PortLimitAndPollIntoSmallBuffer) {
  InprocBus bus;
  for (std::size_t i = 0; i < kInprocMaxPorts; ++i) ASSERT_NE(bus.attach(), nullptr);
  EXPECT_EQ(bus.attach(), nullptr);
  Bus3 t;
  for (std::uint8_t i = 0; i < 5; ++i) ASSERT_EQ(t.a->send(frame(0x100, i)), Status::kOk);
  (void)t.bus.deliver(1);
  std::array<Frame, 2> small{};
  EXPECT_EQ(t.b->poll(small), 2u);
  EXPECT_EQ(small[1].data[0], 1);
  EXPECT_EQ(t.b->poll(small), 2u);
  EXPECT_EQ(small[0].data[0], 2);
  EXPECT_EQ(t.b->poll(small), 1u);
  EXPECT_EQ(t.b->poll(small), 0u);
  EXPECT_EQ(t.b->poll(std::span<Frame>{}), 0u);
}

TEST(InprocBus, FullTransmitQueueIsAStatusAndCounted) {
  Bus3 t;
  for (std::size_t i = 0; i < kInprocPendingDepth; ++i) ASSERT_EQ(t.a->send(frame(0x100)), Status::kOk);
  EXPECT_EQ(t.a->send(frame(0x100)), Status::kQueueFull);
  EXPECT_EQ(t.b->send(frame(0x100)), Status::kQueueFull);
  EXPECT_EQ(t.a->counters().tx_dropped, 1u);
  EXPECT_EQ(t.a->counters().tx_frames, kInprocPendingDepth);
  (void)t.bus.deliver(1);
  EXPECT_EQ(t.a->send(frame(0x100)), Status::kOk);
}

TEST(InprocBus, InvalidFrameIsRefused) {
  Bus3 t;
  EXPECT_EQ(t.a->send(frame(0x800)), Status::kInvalidFrame);
  EXPECT_EQ(t.a->send(frame(0x100, 0, 9)), Status::kInvalidFrame);
  EXPECT_EQ(t.a->counters().tx_dropped, 2u);
  EXPECT_EQ(t.bus.pending(), 0u);
}

TEST(InprocBus, ReceiveOverflowKeepsOldestAndCounts) {
  Bus3 t;
  for (std::size_t i = 0; i < kInprocRxDepth + 3; ++i) {
    ASSERT_EQ(t.a->send(frame(0x100, static_cast<std::uint8_t>(i))), Status::kOk);
    if (i % 32 == 31) (void)t.bus.deliver(i);
  }
  (void)t.bus.deliver(1000);
  EXPECT_EQ(t.b->counters().rx_frames, kInprocRxDepth);
  EXPECT_EQ(t.b->counters().rx_overflow, 3u);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), kInprocRxDepth);
  EXPECT_EQ(out[0].data[0], 0);
  EXPECT_EQ(out[kInprocRxDepth - 1].data[0], kInprocRxDepth - 1);
}

TEST(InprocBus, AcceptanceFilters) {
  Bus3 t;
  const std::array<Filter, 2> filters = {{{0x180, 0x780, false}, {0x700, 0x780, false}}};
  ASSERT_EQ(t.b->set_filters(filters), Status::kOk);
  std::array<Filter, kMaxFilters + 1> too_many{};
  EXPECT_EQ(t.b->set_filters(too_many), Status::kNoSpace);
  for (std::uint32_t id : {0x181u, 0x201u, 0x705u, 0x080u}) ASSERT_EQ(t.a->send(frame(id)), Status::kOk);
  (void)t.bus.deliver(1);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), 2u);
  EXPECT_EQ(out[0].id, 0x181u);
  EXPECT_EQ(out[1].id, 0x705u);
  EXPECT_EQ(t.b->counters().filtered, 2u);
  EXPECT_EQ(t.c->counters().filtered, 0u);
  ASSERT_EQ(t.b->set_filters({}), Status::kOk);  // none = accept all
  ASSERT_EQ(t.a->send(frame(0x201)), Status::kOk);
  (void)t.bus.deliver(2);
  EXPECT_EQ(drain(*t.b, out), 1u);
}

TEST(InprocBus, BusOffPortNeitherSendsNorReceives) {
  Bus3 t;
  t.b->set_bus_state(BusState::kBusOff);
  EXPECT_EQ(t.b->send(frame(0x100)), Status::kBusOff);
  EXPECT_EQ(t.b->counters().tx_dropped, 1u);
  ASSERT_EQ(t.a->send(frame(0x101)), Status::kOk);
  (void)t.bus.deliver(1);
  std::array<Frame, 128> out{};
  EXPECT_EQ(drain(*t.b, out), 0u);
  EXPECT_EQ(drain(*t.c, out), 1u);
  t.b->set_bus_state(BusState::kErrorActive);
  EXPECT_EQ(t.b->send(frame(0x100)), Status::kOk);
  t.a->set_bus_state(BusState::kErrorPassive);  // error passive still works
  EXPECT_EQ(t.a->bus_state(), BusState::kErrorPassive);
  EXPECT_EQ(t.a->send(frame(0x100)), Status::kOk);
}

TEST(InprocFaults, DropNthFrameOfAnId) {
  Bus3 t;
  ASSERT_EQ(t.bus.add_fault({FaultKind::kDrop, 0x181, false, 2}), Status::kOk);
  for (std::uint8_t i = 0; i < 3; ++i) ASSERT_EQ(t.a->send(frame(0x181, i)), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x182, 9)), Status::kOk);
  (void)t.bus.deliver(1);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), 3u);
  EXPECT_EQ(out[0].data[0], 0);
  EXPECT_EQ(out[1].data[0], 2);
  EXPECT_EQ(out[2].id, 0x182u);
  EXPECT_EQ(t.bus.faults_applied(), 1u);
}

TEST(InprocFaults, DropEveryFrameWithNthZero) {
  Bus3 t;
  ASSERT_EQ(t.bus.add_fault({FaultKind::kDrop, 0x181, false, 0}), Status::kOk);
  for (int i = 0; i < 4; ++i) ASSERT_EQ(t.a->send(frame(0x181)), Status::kOk);
  (void)t.bus.deliver(1);
  EXPECT_EQ(t.b->rx_pending(), 0u);
  t.bus.clear_faults();
  ASSERT_EQ(t.a->send(frame(0x181)), Status::kOk);
  (void)t.bus.deliver(2);
  EXPECT_EQ(t.b->rx_pending(), 1u);
}

TEST(InprocFaults, DelayByDeliveries) {
  Bus3 t;
  ASSERT_EQ(t.bus.add_fault({FaultKind::kDelayDeliveries, 0x181, false, 1, 2}), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x181, 1)), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x182, 2)), Status::kOk);
  std::array<Frame, 128> out{};
  EXPECT_EQ(t.bus.deliver(10), 1u);
  ASSERT_EQ(drain(*t.b, out), 1u);
  EXPECT_EQ(out[0].id, 0x182u);
  EXPECT_EQ(t.bus.deliver(20), 0u);
  EXPECT_EQ(t.bus.deliver(30), 1u);
  ASSERT_EQ(drain(*t.b, out), 1u);
  EXPECT_EQ(out[0].id, 0x181u);
  EXPECT_EQ(out[0].timestamp_ns, 30u);
}

TEST(InprocFaults, DelayByTime) {
  Bus3 t;
  (void)t.bus.deliver(1000);
  ASSERT_EQ(t.bus.add_fault({FaultKind::kDelayTime, 0x181, false, 1, 0, 500}), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x181)), Status::kOk);
  EXPECT_EQ(t.bus.deliver(1499), 0u);
  EXPECT_EQ(t.bus.deliver(1500), 1u);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), 1u);
  EXPECT_EQ(out[0].timestamp_ns, 1500u);
}

TEST(InprocFaults, CorruptAByteOfTheNthFrame) {
  Bus3 t;
  FaultRule r{FaultKind::kCorrupt, 0x181, false, 2};
  r.byte_index = 1;
  r.xor_mask = 0x0F;
  ASSERT_EQ(t.bus.add_fault(r), Status::kOk);
  for (int i = 0; i < 3; ++i) ASSERT_EQ(t.a->send(frame(0x181, 0, 2)), Status::kOk);
  (void)t.bus.deliver(1);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), 3u);
  EXPECT_EQ(out[0].data[1], 0x00);
  EXPECT_EQ(out[1].data[1], 0x0F);
  EXPECT_EQ(out[2].data[1], 0x00);
  // byte beyond the length: no effect, no out-of-bounds write
  Bus3 u;
  r.byte_index = 63;
  r.nth = 0;
  ASSERT_EQ(u.bus.add_fault(r), Status::kOk);
  ASSERT_EQ(u.a->send(frame(0x181, 5, 1)), Status::kOk);
  (void)u.bus.deliver(1);
  ASSERT_EQ(drain(*u.b, out), 1u);
  EXPECT_EQ(out[0].data[0], 5);
}

TEST(InprocFaults, DuplicateAndReorder) {
  Bus3 t;
  ASSERT_EQ(t.bus.add_fault({FaultKind::kDuplicate, 0x181, false, 1}), Status::kOk);
  ASSERT_EQ(t.bus.add_fault({FaultKind::kReorder, 0x281, false, 1}), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x181)), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x281)), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x381)), Status::kOk);
  EXPECT_EQ(t.bus.deliver(1), 4u);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), 4u);
  EXPECT_EQ(out[0].id, 0x181u);
  EXPECT_EQ(out[1].id, 0x181u);
  EXPECT_EQ(out[2].id, 0x381u);  // 0x281 swapped with the next frame
  EXPECT_EQ(out[3].id, 0x281u);
}

TEST(InprocFaults, ReorderedLastFrameWaitsForTheNextOne) {
  Bus3 t;
  ASSERT_EQ(t.bus.add_fault({FaultKind::kReorder, 0x281, false, 1}), Status::kOk);
  ASSERT_EQ(t.a->send(frame(0x281)), Status::kOk);
  EXPECT_EQ(t.bus.deliver(1), 0u);
  EXPECT_EQ(t.bus.pending(), 1u);
  ASSERT_EQ(t.a->send(frame(0x381)), Status::kOk);
  EXPECT_EQ(t.bus.deliver(2), 2u);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.c, out), 2u);
  EXPECT_EQ(out[0].id, 0x381u);
  EXPECT_EQ(out[1].id, 0x281u);
}

TEST(InprocFaults, BusOffOnAFrame) {
  Bus3 t;
  ASSERT_EQ(t.bus.add_fault({FaultKind::kBusOff, 0x181, false, 2}), Status::kOk);
  EXPECT_EQ(t.a->send(frame(0x181)), Status::kOk);
  EXPECT_EQ(t.a->send(frame(0x181)), Status::kBusOff);
  EXPECT_EQ(t.a->bus_state(), BusState::kBusOff);
  EXPECT_EQ(t.a->send(frame(0x182)), Status::kBusOff);
  EXPECT_EQ(t.a->counters().tx_dropped, 2u);
}

TEST(InprocFaults, RuleTableIsBounded) {
  InprocBus bus;
  for (std::size_t i = 0; i < kInprocMaxFaults; ++i) ASSERT_EQ(bus.add_fault({FaultKind::kDrop, 1}), Status::kOk);
  EXPECT_EQ(bus.add_fault({FaultKind::kDrop, 1}), Status::kNoSpace);
  EXPECT_EQ(InprocBus{}.add_fault({}), Status::kInvalidArgument);
}

TEST(InprocBus, MonitorWritesCandumpLog) {
  Bus3 t;
  LogMonitor mon;
  t.bus.set_monitor(&mon);
  Frame f = frame(0x123, 0xDE, 4);
  f.data[1] = 0xAD;
  f.data[2] = 0xBE;
  f.data[3] = 0xEF;
  ASSERT_EQ(t.a->send(f), Status::kOk);
  (void)t.bus.deliver(1700000000123456000ull);
  EXPECT_EQ(mon.log, "(1700000000.123456) vcan0 123#DEADBEEF\n");
}

TEST(InprocBus, TimeNeverRunsBackwards) {
  Bus3 t;
  (void)t.bus.deliver(100);
  ASSERT_EQ(t.a->send(frame(0x100)), Status::kOk);
  (void)t.bus.deliver(50);
  std::array<Frame, 128> out{};
  ASSERT_EQ(drain(*t.b, out), 1u);
  EXPECT_EQ(out[0].timestamp_ns, 100u);
}
