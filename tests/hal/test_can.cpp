// CAN frame type: FD lengths, DLC coding, validation, builders, acceptance filters.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>

#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/can/port.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;

TEST(CanFrame, FdLengthsAreExactlyTheIsoSet) {
  constexpr std::array<std::size_t, 16> kValid = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  std::size_t valid = 0;
  for (std::size_t len = 0; len <= 255; ++len) {
    bool expected = false;
    for (std::size_t v : kValid) expected = expected || v == len;
    EXPECT_EQ(is_valid_fd_length(len), expected) << len;
    if (expected) {
      ++valid;
      EXPECT_EQ(dlc_to_length(length_to_dlc(len), true), len);
    } else {
      EXPECT_EQ(length_to_dlc(len), 0xFF);
    }
  }
  EXPECT_EQ(valid, 16u);
  for (std::uint8_t dlc = 9; dlc <= 15; ++dlc) EXPECT_EQ(dlc_to_length(dlc, false), 8u);  // classic: DLC 9..15 = 8
  EXPECT_EQ(dlc_to_length(16, true), 0u);
}

TEST(CanFrame, ValidateEveryLengthClassicAndFd) {
  for (std::size_t len = 0; len <= 64; ++len) {
    Frame f{};
    f.id = 0x123;
    f.len = static_cast<std::uint8_t>(len);
    EXPECT_EQ(validate(f) == Status::kOk, len <= 8) << len;
    f.flags = flag::kFd;
    EXPECT_EQ(validate(f) == Status::kOk, is_valid_fd_length(len)) << len;
    f.flags = flag::kFd | flag::kBrs;
    EXPECT_EQ(validate(f) == Status::kOk, is_valid_fd_length(len)) << len;
  }
}

TEST(CanFrame, ValidateIdsAndFlags) {
  Frame f{};
  f.id = kMaxStandardId;
  EXPECT_EQ(validate(f), Status::kOk);
  f.id = kMaxStandardId + 1;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);
  f.flags = flag::kExtended;
  EXPECT_EQ(validate(f), Status::kOk);
  f.id = kMaxExtendedId;
  EXPECT_EQ(validate(f), Status::kOk);
  f.id = kMaxExtendedId + 1;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);
  f = Frame{};
  f.flags = flag::kRtr | flag::kFd;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);  // no remote FD frames
  f.flags = flag::kBrs;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);  // BRS without FD
  f.flags = flag::kEsi;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);
  f.flags = 0x80;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);  // unknown flag bit
  f.flags = flag::kRtr;
  f.len = 8;
  EXPECT_EQ(validate(f), Status::kOk);
  f.len = 9;
  EXPECT_EQ(validate(f), Status::kInvalidFrame);
}

TEST(CanFrame, Builders) {
  const std::array<std::uint8_t, 4> b4 = {0xDE, 0xAD, 0xBE, 0xEF};
  Frame f{};
  ASSERT_EQ(make_classic(0x123, b4, f), Status::kOk);
  EXPECT_EQ(f.len, 4);
  EXPECT_EQ(f.data[3], 0xEF);
  EXPECT_EQ(f.payload().size(), 4u);
  std::array<std::uint8_t, 9> b9{};
  EXPECT_EQ(make_classic(0x123, b9, f), Status::kInvalidFrame);
  EXPECT_EQ(f.len, 0);
  EXPECT_EQ(make_fd(0x123, b9, f), Status::kInvalidFrame);  // 9 is no FD length
  std::array<std::uint8_t, 12> b12{};
  ASSERT_EQ(make_fd(0x123, b12, f, true), Status::kOk);
  EXPECT_TRUE(f.fd());
  EXPECT_TRUE(f.brs());
  std::array<std::uint8_t, 65> b65{};
  EXPECT_EQ(make_fd(0x123, b65, f), Status::kInvalidFrame);
  ASSERT_EQ(make_classic(0x1ABCDEF0, b4, f, true), Status::kOk);
  EXPECT_TRUE(f.extended());
  EXPECT_EQ(make_classic(0x800, b4, f), Status::kInvalidFrame);
  ASSERT_EQ(make_remote(0x700, 1, f), Status::kOk);
  EXPECT_TRUE(f.rtr());
  EXPECT_EQ(f.payload().size(), 0u);
  EXPECT_EQ(make_remote(0x700, 9, f), Status::kInvalidFrame);
}

TEST(CanFrame, SameContentIgnoresTimestampAndBytesPastLength) {
  Frame a{};
  a.id = 1;
  a.len = 2;
  a.data[0] = 1;
  Frame b = a;
  b.timestamp_ns = 99;
  b.data[5] = 7;
  EXPECT_TRUE(same_content(a, b));
  b.data[1] = 3;
  EXPECT_FALSE(same_content(a, b));
}

TEST(CanFilter, SocketCanSemantics) {
  Frame f{};
  f.id = 0x181;
  EXPECT_TRUE(filter_matches({0x180, 0x780, false}, f));   // any TPDO1
  EXPECT_FALSE(filter_matches({0x200, 0x780, false}, f));
  EXPECT_TRUE(filter_matches({0x000, 0x000, false}, f));   // mask 0: every standard frame
  EXPECT_FALSE(filter_matches({0x181, 0x7FF, true}, f));   // IDE must match
  f.flags = flag::kExtended;
  EXPECT_TRUE(filter_matches({0x181, 0x1FFFFFFF, true}, f));
}

TEST(Status, EveryStatusHasAName) {
  for (int s = 0; s <= static_cast<int>(Status::kUnsupported); ++s) {
    EXPECT_STRNE(to_string(static_cast<Status>(s)), "unknown status") << s;
  }
  EXPECT_STREQ(to_string(static_cast<Status>(200)), "unknown status");
}
