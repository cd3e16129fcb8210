// SocketCanPort without a CAN bus (issue 10): what runs on any host, including one whose
// kernel has no CAN at all: the error-frame decoder and the errno mapping (pure), and a
// port that is closed or cannot open. The port on a bus: test_socketcan.cpp, in the VM.
#include <gtest/gtest.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdint>

#include "lwrctl/hal/can/socketcan_port.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;
using namespace std::chrono_literals;

namespace {
// Error classes and controller bits of linux/can/error.h, spelled out: they are kernel
// ABI, and this test must not include Linux headers to check the code that does.
constexpr std::uint32_t kErrTxTimeout = 0x001, kErrCrtl = 0x004, kErrAck = 0x020,
                        kErrBusOff = 0x040, kErrRestarted = 0x100, kErrCnt = 0x200;
constexpr std::uint8_t kCrtlRxOverflow = 0x01, kCrtlTxOverflow = 0x02, kCrtlRxWarning = 0x04,
                       kCrtlTxWarning = 0x08, kCrtlRxPassive = 0x10, kCrtlTxPassive = 0x20,
                       kCrtlActive = 0x40;

ErrorFrameEffect decode(std::uint32_t error_class, std::uint8_t crtl = 0, std::uint8_t tec = 0,
                        std::uint8_t rec = 0) {
  const std::array<std::uint8_t, 8> data = {0, crtl, 0, 0, 0, 0, tec, rec};
  return decode_error_frame(error_class, data);
}
}  // namespace

TEST(SocketCanErrorFrames, PassiveBitsOfEitherDirectionMeanErrorPassive) {
  for (const std::uint8_t bit : {kCrtlRxPassive, kCrtlTxPassive}) {
    const ErrorFrameEffect e = decode(kErrCrtl, bit);
    EXPECT_TRUE(e.state_changed);
    EXPECT_EQ(e.state, BusState::kErrorPassive);
    EXPECT_FALSE(e.bus_off);
  }
}

TEST(SocketCanErrorFrames, WarningIsStillErrorActive) {
  for (const std::uint8_t bit : {kCrtlRxWarning, kCrtlTxWarning}) {
    const ErrorFrameEffect e = decode(kErrCrtl, bit);
    EXPECT_TRUE(e.state_changed);  // e.g. passive -> warning: back to error active
    EXPECT_EQ(e.state, BusState::kErrorActive);
    EXPECT_TRUE(e.warning);
  }
  const ErrorFrameEffect active = decode(kErrCrtl, kCrtlActive);
  EXPECT_EQ(active.state, BusState::kErrorActive);
  EXPECT_TRUE(active.warning_cleared);
  // Passive wins over a warning bit in the same frame.
  EXPECT_EQ(decode(kErrCrtl, kCrtlTxWarning | kCrtlRxPassive).state, BusState::kErrorPassive);
}

TEST(SocketCanErrorFrames, OverflowsAndCountersChangeNoState) {
  const ErrorFrameEffect rx = decode(kErrCrtl, kCrtlRxOverflow);
  EXPECT_TRUE(rx.controller_rx_overflow);
  EXPECT_FALSE(rx.controller_tx_overflow);
  EXPECT_FALSE(rx.state_changed);
  EXPECT_TRUE(decode(kErrCrtl, kCrtlTxOverflow).controller_tx_overflow);
  const ErrorFrameEffect cnt = decode(kErrCnt, 0, 200, 17);
  EXPECT_TRUE(cnt.has_counters);
  EXPECT_EQ(cnt.tx_error_counter, 200);
  EXPECT_EQ(cnt.rx_error_counter, 17);
  EXPECT_FALSE(cnt.state_changed);
  // Controller bits without CAN_ERR_CRTL in the class are not read.
  EXPECT_FALSE(decode(kErrCnt, kCrtlTxPassive).state_changed);
  EXPECT_FALSE(decode(kErrCnt, kCrtlRxOverflow).controller_rx_overflow);
}

TEST(SocketCanErrorFrames, BusOffAndRestart) {
  const ErrorFrameEffect off = decode(kErrBusOff);
  EXPECT_TRUE(off.bus_off);
  EXPECT_EQ(off.state, BusState::kBusOff);
  EXPECT_TRUE(off.state_changed);
  // Bus-off outranks the controller bits of the same frame ...
  EXPECT_EQ(decode(kErrBusOff | kErrCrtl, kCrtlTxPassive).state, BusState::kBusOff);
  // ... and a restart, the newest event, outranks bus-off.
  const ErrorFrameEffect restart = decode(kErrRestarted | kErrBusOff);
  EXPECT_TRUE(restart.restarted);
  EXPECT_EQ(restart.state, BusState::kErrorActive);
  EXPECT_TRUE(restart.warning_cleared);
}

TEST(SocketCanErrorFrames, DriverEventsAreFlagged) {
  EXPECT_TRUE(decode(kErrTxTimeout).tx_timeout);
  EXPECT_TRUE(decode(kErrAck).no_ack);
  const ErrorFrameEffect none = decode(0);
  EXPECT_FALSE(none.state_changed || none.tx_timeout || none.no_ack || none.bus_off ||
               none.restarted);
}

TEST(SocketCanSend, ErrnoMapsToThePortStatuses) {
  EXPECT_EQ(send_errno_status(ENOBUFS), Status::kQueueFull);
  EXPECT_EQ(send_errno_status(EAGAIN), Status::kQueueFull);
  EXPECT_EQ(send_errno_status(EWOULDBLOCK), Status::kQueueFull);
  EXPECT_EQ(send_errno_status(ENETDOWN), Status::kBusOff);
  EXPECT_EQ(send_errno_status(EINVAL), Status::kInvalidFrame);
  EXPECT_EQ(send_errno_status(EMSGSIZE), Status::kInvalidFrame);
  EXPECT_EQ(send_errno_status(ENODEV), Status::kInvalidArgument);
  EXPECT_EQ(send_errno_status(EBADF), Status::kInvalidArgument);
  EXPECT_EQ(send_errno_status(EPERM), Status::kUnsupported);
}

TEST(SocketCanPortClosed, RefusesAndCountsWithoutASocket) {
  SocketCanPort p;
  EXPECT_FALSE(p.is_open());
  Frame f{};
  ASSERT_EQ(make_classic(0x123, std::array<std::uint8_t, 2>{1, 2}, f), Status::kOk);
  EXPECT_EQ(p.send(f), Status::kInvalidArgument);
  EXPECT_EQ(p.counters().tx_dropped, 1u);
  EXPECT_EQ(p.counters().tx_frames, 0u);
  std::array<Frame, 4> out{};
  EXPECT_EQ(p.poll(out), 0u);
  EXPECT_FALSE(p.wait(1ms));
  EXPECT_EQ(p.poll_wait(out, 1s), 0u);  // closed: at once, not after the timeout
  EXPECT_EQ(p.close(), Status::kInvalidArgument);
  std::array<Filter, kMaxFilters + 1> many{};
  EXPECT_EQ(p.set_filters(many), Status::kNoSpace);
  EXPECT_EQ(p.set_filters(std::span<const Filter>(many.data(), kMaxFilters)), Status::kOk);
  EXPECT_EQ(p.bus_state(), BusState::kErrorActive);
}

TEST(SocketCanPortClosed, OpenFailsWithAStatusNeverAnException) {
  SocketCanPort p;
  EXPECT_EQ(p.open(nullptr), Status::kInvalidArgument);
  EXPECT_EQ(p.open(""), Status::kInvalidArgument);
  EXPECT_EQ(p.open("an-interface-name-longer-than-ifnamsiz"), Status::kInvalidArgument);
  // No such interface: kInvalidArgument (ENODEV), or kUnsupported where the kernel has
  // no CAN at all (EAFNOSUPPORT), as on the project's build machines.
  const Status s = p.open("lwrctl-none0");
  EXPECT_TRUE(s == Status::kInvalidArgument || s == Status::kUnsupported) << to_string(s);
  EXPECT_NE(p.last_errno(), 0);
  if (s == Status::kUnsupported) {
    EXPECT_EQ(p.last_errno(), EAFNOSUPPORT);
  } else {
    EXPECT_EQ(p.last_errno(), ENODEV);
  }
  EXPECT_FALSE(p.is_open());
  EXPECT_EQ(p.native_handle(), -1);
}
