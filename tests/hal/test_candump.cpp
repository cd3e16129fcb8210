// candump log format: writer against can-utils' spelling, parser, round trip,
// malformed lines, buffer bounds.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "lwrctl/hal/can/candump.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;

namespace {
std::string fmt(const Frame& f, std::string_view iface = "vcan0") {
  std::array<char, kCandumpLineMax> buf{};
  std::size_t n = 0;
  const Status s = format_candump(f, iface, buf, n);
  if (s != Status::kOk) return std::string("error: ") + to_string(s);
  return std::string(buf.data(), n);
}
Frame bytes(std::uint32_t id, std::initializer_list<std::uint8_t> b, std::uint8_t flags = 0) {
  Frame f{};
  f.id = id;
  f.flags = flags;
  for (std::uint8_t x : b) f.data[f.len++] = x;
  f.timestamp_ns = 1700000000123456789ull;
  return f;
}
}  // namespace

TEST(Candump, WriterMatchesCanUtils) {
  EXPECT_EQ(fmt(bytes(0x123, {0xDE, 0xAD, 0xBE, 0xEF})), "(1700000000.123456) vcan0 123#DEADBEEF\n");
  EXPECT_EQ(fmt(bytes(0x123, {0xAA, 0xBB}, flag::kFd | flag::kBrs)), "(1700000000.123456) vcan0 123##1AABB\n");
  EXPECT_EQ(fmt(bytes(0x123, {0xAA}, flag::kFd)), "(1700000000.123456) vcan0 123##0AA\n");
  EXPECT_EQ(fmt(bytes(0x123, {}, flag::kFd | flag::kBrs | flag::kEsi)), "(1700000000.123456) vcan0 123##3\n");
  EXPECT_EQ(fmt(bytes(0x1ABCDEF0, {0x01}, flag::kExtended)), "(1700000000.123456) vcan0 1ABCDEF0#01\n");
  EXPECT_EQ(fmt(bytes(0x000, {0x01, 0x00})), "(1700000000.123456) vcan0 000#0100\n");
  EXPECT_EQ(fmt(bytes(0x080, {})), "(1700000000.123456) vcan0 080#\n");
  Frame r = bytes(0x701, {}, flag::kRtr);
  EXPECT_EQ(fmt(r), "(1700000000.123456) vcan0 701#R\n");
  r.len = 1;
  EXPECT_EQ(fmt(r), "(1700000000.123456) vcan0 701#R1\n");
  Frame z = bytes(0x7FF, {0x00});
  z.timestamp_ns = 5;
  EXPECT_EQ(fmt(z, "can1"), "(0000000000.000000) can1 7FF#00\n");
}

TEST(Candump, WriterRejectsBadInputAndSmallBuffers) {
  EXPECT_EQ(fmt(bytes(0x800, {})), "error: invalid frame");
  EXPECT_EQ(fmt(bytes(0x100, {}), ""), "error: invalid argument");
  EXPECT_EQ(fmt(bytes(0x100, {}), "a b"), "error: invalid argument");
  EXPECT_EQ(fmt(bytes(0x100, {}), "0123456789abcdef"), "error: invalid argument");
  const Frame f = bytes(0x123, {0xDE, 0xAD, 0xBE, 0xEF});
  const std::string full = fmt(f);
  std::array<char, 128> buf{};
  for (std::size_t cap = 0; cap < full.size(); ++cap) {
    std::size_t n = 99;
    EXPECT_EQ(format_candump(f, "vcan0", std::span<char>(buf.data(), cap), n), Status::kNoSpace) << cap;
    EXPECT_EQ(n, 0u);
  }
  std::size_t n = 0;
  EXPECT_EQ(format_candump(f, "vcan0", std::span<char>(buf.data(), full.size()), n), Status::kOk);
  EXPECT_EQ(n, full.size());
}

TEST(Candump, LongestLineFits) {
  Frame f{};
  f.id = kMaxExtendedId;
  f.flags = flag::kFd | flag::kBrs | flag::kEsi | flag::kExtended;
  f.len = 64;
  f.timestamp_ns = UINT64_MAX;
  std::array<char, kCandumpLineMax> buf{};
  std::size_t n = 0;
  ASSERT_EQ(format_candump(f, "0123456789abcde", buf, n), Status::kOk);
  Frame back{};
  std::string_view iface;
  ASSERT_EQ(parse_candump(std::string_view(buf.data(), n), back, iface), Status::kOk);
  EXPECT_TRUE(same_content(f, back));
  EXPECT_EQ(back.timestamp_ns, (UINT64_MAX / 1000u) * 1000u);  // microsecond resolution
}

TEST(Candump, ParserReadsEveryForm) {
  Frame f{};
  std::string_view iface;
  ASSERT_EQ(parse_candump("(1700000000.123456) vcan0 123##1AABB\n", f, iface), Status::kOk);
  EXPECT_EQ(iface, "vcan0");
  EXPECT_EQ(f.id, 0x123u);
  EXPECT_TRUE(f.fd());
  EXPECT_TRUE(f.brs());
  EXPECT_EQ(f.len, 2);
  EXPECT_EQ(f.data[1], 0xBB);
  EXPECT_EQ(f.timestamp_ns, 1700000000123456000ull);
  ASSERT_EQ(parse_candump("(1.000001) can0 12345678#deadbeef\r\n", f, iface), Status::kOk);
  EXPECT_TRUE(f.extended());
  EXPECT_EQ(f.data[0], 0xDE);
  EXPECT_EQ(f.timestamp_ns, 1000001000u);
  ASSERT_EQ(parse_candump("(1.000001) can0 701#R", f, iface), Status::kOk);
  EXPECT_TRUE(f.rtr());
  EXPECT_EQ(f.len, 0);
  ASSERT_EQ(parse_candump("(1.000001) can0 701#R8", f, iface), Status::kOk);
  EXPECT_EQ(f.len, 8);
  ASSERT_EQ(parse_candump("(1.000001) can0 080#", f, iface), Status::kOk);
  EXPECT_EQ(f.len, 0);
}

TEST(Candump, ParserRejectsMalformedLines) {
  const char* bad[] = {
      "",
      "1700000000.123456) vcan0 123#00",
      "(1700000000.12345) vcan0 123#00",      // 5 digit fraction
      "(1700000000.1234567) vcan0 123#00",    // 7 digit fraction
      "(.123456) vcan0 123#00",
      "(1700000000.123456)vcan0 123#00",
      "(1700000000.123456) vcan0123#00",
      "(1700000000.123456)  123#00",
      "(1700000000.123456) vcan0 12#00",       // 2 hex digits: neither form
      "(1700000000.123456) vcan0 1234#00",
      "(1700000000.123456) vcan0 123456789#00",
      "(1700000000.123456) vcan0 123 00",
      "(1700000000.123456) vcan0 123#0",       // odd nibble count
      "(1700000000.123456) vcan0 123#0G",
      "(1700000000.123456) vcan0 123#000102030405060708",  // 9 bytes classic
      "(1700000000.123456) vcan0 123##",       // no flags nibble
      "(1700000000.123456) vcan0 123##8AA",    // unknown flag bit
      "(1700000000.123456) vcan0 123#R9",
      "(1700000000.123456) vcan0 123#R1x",
      "(99999999999999999999.000000) vcan0 123#00",  // overflows the ns timestamp
  };
  for (const char* line : bad) {
    Frame f{};
    std::string_view iface;
    EXPECT_EQ(parse_candump(line, f, iface), Status::kParseError) << line;
  }
  Frame f{};
  std::string_view iface;
  // well-formed but FD length 9 is not a valid FD length; classic id 0x800 > 11 bits
  EXPECT_EQ(parse_candump("(1.000000) vcan0 123##0000102030405060708", f, iface), Status::kInvalidFrame);
  EXPECT_EQ(parse_candump("(1.000000) vcan0 800#00", f, iface), Status::kInvalidFrame);
}

TEST(Candump, RoundTripEveryFdLength) {
  for (std::size_t len : {0u, 1u, 7u, 8u, 12u, 16u, 20u, 24u, 32u, 48u, 64u}) {
    Frame f{};
    f.id = 0x5A5;
    f.flags = flag::kFd | flag::kBrs;
    f.len = static_cast<std::uint8_t>(len);
    for (std::size_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(i * 37u);
    f.timestamp_ns = 1234567890123456000ull;
    const std::string line = fmt(f);
    Frame back{};
    std::string_view iface;
    ASSERT_EQ(parse_candump(line, back, iface), Status::kOk) << line;
    EXPECT_TRUE(same_content(f, back)) << line;
    EXPECT_EQ(back.timestamp_ns, f.timestamp_ns);
  }
}
