// Expedited SDO client (CiA 301 §7.2.4.3): request bytes, responses, every command
// byte, aborts (every code of Table 22 by name), timeouts, malformed responses.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <set>

#include "lwrctl/hal/cia301/sdo.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::cia301;
using lwrctl::hal::can::Frame;

namespace {
constexpr std::uint8_t kNode = 5;
constexpr std::uint64_t kTimeout = 50'000'000;  // 50 ms

Frame response(std::uint8_t cs, std::uint16_t index, std::uint8_t sub, std::uint32_t data, std::uint8_t node = kNode) {
  Frame f{};
  f.id = 0x580u + node;
  f.len = 8;
  f.data[0] = cs;
  f.data[1] = static_cast<std::uint8_t>(index & 0xFF);
  f.data[2] = static_cast<std::uint8_t>(index >> 8);
  f.data[3] = sub;
  for (std::size_t i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(data >> (8 * i));
  return f;
}
std::uint32_t u32(const Frame& f, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(f.data[at + i]) << (8 * i);
  return v;
}
}  // namespace

TEST(Sdo, DownloadRequestBytes) {
  const std::uint8_t expected_cs[] = {0x2F, 0x2B, 0x27, 0x23};  // 1..4 bytes, e = s = 1
  for (std::uint8_t size = 1; size <= 4; ++size) {
    Frame f{};
    ASSERT_EQ(encode_download_request(kNode, 0x6060, 0x00, 0xAABBCCDD, size, f), Status::kOk);
    EXPECT_EQ(f.id, 0x605u);
    EXPECT_EQ(f.len, 8);
    EXPECT_EQ(f.data[0], expected_cs[size - 1]);
    EXPECT_EQ(f.data[1], 0x60);
    EXPECT_EQ(f.data[2], 0x60);
    EXPECT_EQ(f.data[3], 0x00);
    const std::uint32_t mask = size == 4 ? 0xFFFFFFFFu : ((1u << (8 * size)) - 1u);
    EXPECT_EQ(u32(f, 4), 0xAABBCCDDu & mask);  // unused bytes are 0
  }
  Frame f{};
  EXPECT_EQ(encode_download_request(kNode, 0x6060, 0, 0, 0, f), Status::kInvalidArgument);
  EXPECT_EQ(encode_download_request(kNode, 0x6060, 0, 0, 5, f), Status::kInvalidArgument);
  EXPECT_EQ(encode_download_request(0, 0x6060, 0, 0, 1, f), Status::kInvalidArgument);
  EXPECT_EQ(encode_download_request(128, 0x6060, 0, 0, 1, f), Status::kInvalidArgument);
  ASSERT_EQ(encode_upload_request(kNode, 0x6041, 0, f), Status::kOk);
  EXPECT_EQ(f.data[0], 0x40);
  ASSERT_EQ(encode_abort(kNode, true, 0x1000, 1, 0x06020000, f), Status::kOk);
  EXPECT_EQ(f.id, 0x605u);
  EXPECT_EQ(f.data[0], 0x80);
  EXPECT_EQ(u32(f, 4), 0x06020000u);
}

TEST(Sdo, DownloadCompletes) {
  SdoClient c;
  Frame req{}, abort{};
  ASSERT_EQ(c.start_download(kNode, 0x6060, 0, 10, 1, 0, kTimeout, req), Status::kOk);
  EXPECT_TRUE(c.busy());
  EXPECT_EQ(c.start_upload(kNode, 0x6061, 0, 0, kTimeout, req), Status::kBusy);
  EXPECT_EQ(c.on_frame(response(0x60, 0x6060, 0, 0, 6), abort), SdoRx::kIgnored);  // other node
  EXPECT_EQ(c.on_frame(response(0x60, 0x6060, 0, 0), abort), SdoRx::kCompleted);
  EXPECT_EQ(c.state(), SdoTransfer::kDone);
  EXPECT_EQ(c.on_frame(response(0x60, 0x6060, 0, 0), abort), SdoRx::kIgnored);  // nothing running
}

TEST(Sdo, UploadEverySize) {
  const std::uint8_t cs[] = {0x4F, 0x4B, 0x47, 0x43};
  for (std::uint8_t size = 1; size <= 4; ++size) {
    SdoClient c;
    Frame req{}, abort{};
    ASSERT_EQ(c.start_upload(kNode, 0x6041, 0, 0, kTimeout, req), Status::kOk);
    ASSERT_EQ(c.on_frame(response(cs[size - 1], 0x6041, 0, 0x11223344), abort), SdoRx::kCompleted);
    EXPECT_EQ(c.size(), size);
    const std::uint32_t mask = size == 4 ? 0xFFFFFFFFu : ((1u << (8 * size)) - 1u);
    EXPECT_EQ(c.value(), 0x11223344u & mask);
  }
  SdoClient c;
  Frame req{}, abort{};
  ASSERT_EQ(c.start_upload(kNode, 0x6041, 0, 0, kTimeout, req), Status::kOk);
  ASSERT_EQ(c.on_frame(response(0x42, 0x6041, 0, 0x11223344), abort), SdoRx::kCompleted);  // size not indicated
  EXPECT_EQ(c.size(), 0);
  EXPECT_EQ(c.value(), 0x11223344u);
}

TEST(Sdo, EveryCommandByteOfADownloadResponse) {
  int completed = 0;
  for (int cs = 0; cs < 256; ++cs) {
    SdoClient c;
    Frame req{}, abort{};
    ASSERT_EQ(c.start_download(kNode, 0x6071, 0, 0, 2, 0, kTimeout, req), Status::kOk);
    const SdoRx rx = c.on_frame(response(static_cast<std::uint8_t>(cs), 0x6071, 0, 0), abort);
    if (cs == 0x60) {
      EXPECT_EQ(rx, SdoRx::kCompleted);
      ++completed;
    } else if (cs == 0x80) {
      EXPECT_EQ(rx, SdoRx::kServerAborted);
    } else {
      ASSERT_EQ(rx, SdoRx::kProtocolError) << cs;
      EXPECT_EQ(c.state(), SdoTransfer::kFailed);
      EXPECT_EQ(c.abort_code(), 0x05040001u);  // command specifier not valid
      EXPECT_EQ(abort.id, 0x605u);
      EXPECT_EQ(abort.data[0], 0x80);
      EXPECT_EQ(u32(abort, 4), 0x05040001u);
    }
  }
  EXPECT_EQ(completed, 1);
}

TEST(Sdo, EveryCommandByteOfAnUploadResponse) {
  int completed = 0;
  for (int cs = 0; cs < 256; ++cs) {
    SdoClient c;
    Frame req{}, abort{};
    ASSERT_EQ(c.start_upload(kNode, 0x6041, 0, 0, kTimeout, req), Status::kOk);
    const SdoRx rx = c.on_frame(response(static_cast<std::uint8_t>(cs), 0x6041, 0, 0), abort);
    // scs = 2 (bits 7-5 = 010), t = 0, e = 1: expedited response; any n / s.
    const bool expedited = (cs & 0xF2) == 0x42;
    if (expedited) {
      EXPECT_EQ(rx, SdoRx::kCompleted) << cs;
      ++completed;
    } else if (cs == 0x80) {
      EXPECT_EQ(rx, SdoRx::kServerAborted);
    } else {
      EXPECT_EQ(rx, SdoRx::kProtocolError) << cs;
      EXPECT_FALSE(c.busy());
    }
  }
  EXPECT_EQ(completed, 8);
}

TEST(Sdo, MalformedResponses) {
  SdoClient c;
  Frame req{}, abort{};
  ASSERT_EQ(c.start_download(kNode, 0x6071, 0, 0, 2, 0, kTimeout, req), Status::kOk);
  Frame shortf = response(0x60, 0x6071, 0, 0);
  shortf.len = 4;
  EXPECT_EQ(c.on_frame(shortf, abort), SdoRx::kProtocolError);
  EXPECT_EQ(c.abort_code(), 0x08000000u);
  ASSERT_EQ(c.start_download(kNode, 0x6071, 0, 0, 2, 0, kTimeout, req), Status::kOk);
  EXPECT_EQ(c.on_frame(response(0x60, 0x6072, 0, 0), abort), SdoRx::kProtocolError);  // wrong index
  ASSERT_EQ(c.start_download(kNode, 0x6071, 0, 0, 2, 0, kTimeout, req), Status::kOk);
  EXPECT_EQ(c.on_frame(response(0x60, 0x6071, 1, 0), abort), SdoRx::kProtocolError);  // wrong sub
  ASSERT_EQ(c.start_upload(kNode, 0x1008, 0, 0, kTimeout, req), Status::kOk);
  EXPECT_EQ(c.on_frame(response(0x41, 0x1008, 0, 20), abort), SdoRx::kProtocolError);  // segmented
  EXPECT_EQ(c.abort_code(), 0x05040001u);
  ASSERT_EQ(c.start_upload(kNode, 0x1008, 0, 0, kTimeout, req), Status::kOk);
  Frame ext = response(0x43, 0x1008, 0, 0);
  ext.flags = can::flag::kExtended;
  EXPECT_EQ(c.on_frame(ext, abort), SdoRx::kIgnored);
  EXPECT_TRUE(c.busy());
}

TEST(Sdo, ServerAbort) {
  SdoClient c;
  Frame req{}, abort{};
  ASSERT_EQ(c.start_download(kNode, 0x6041, 0, 0, 2, 0, kTimeout, req), Status::kOk);
  EXPECT_EQ(c.on_frame(response(0x80, 0x6041, 0, 0x06010002), abort), SdoRx::kServerAborted);
  EXPECT_EQ(c.state(), SdoTransfer::kAborted);
  EXPECT_EQ(c.abort_code(), 0x06010002u);
  EXPECT_STREQ(sdo_abort_name(c.abort_code()), "Attempt to write a read only object");
}

TEST(Sdo, TimeoutWithTimeAsInput) {
  SdoClient c;
  Frame req{}, abort{};
  ASSERT_EQ(c.start_upload(kNode, 0x6041, 0, 1000, kTimeout, req), Status::kOk);
  EXPECT_FALSE(c.check_timeout(1000 + kTimeout - 1, abort));
  ASSERT_TRUE(c.check_timeout(1000 + kTimeout, abort));
  EXPECT_EQ(c.state(), SdoTransfer::kTimedOut);
  EXPECT_EQ(abort.id, 0x605u);
  EXPECT_EQ(abort.data[0], 0x80);
  EXPECT_EQ(abort.data[1], 0x41);
  EXPECT_EQ(abort.data[2], 0x60);
  EXPECT_EQ(u32(abort, 4), 0x05040000u);
  EXPECT_FALSE(c.check_timeout(1000 + 2 * kTimeout, abort));
  EXPECT_EQ(c.on_frame(response(0x4B, 0x6041, 0, 0), abort), SdoRx::kIgnored);  // late response
}

TEST(SdoAbortCodes, EveryCodeOfTable22HasItsName) {
  struct Row {
    std::uint32_t code;
    const char* name;
  };
  const Row expected[] = {
      {0x05030000, "Toggle bit not alternated"},
      {0x05040000, "SDO protocol timed out"},
      {0x05040001, "Client/server command specifier not valid or unknown"},
      {0x05040002, "Invalid block size (block mode only)"},
      {0x05040003, "Invalid sequence number (block mode only)"},
      {0x05040004, "CRC error (block mode only)"},
      {0x05040005, "Out of memory"},
      {0x06010000, "Unsupported access to an object"},
      {0x06010001, "Attempt to read a write only object"},
      {0x06010002, "Attempt to write a read only object"},
      {0x06020000, "Object does not exist in the object dictionary"},
      {0x06040041, "Object cannot be mapped to the PDO"},
      {0x06040042, "The number and length of the objects to be mapped would exceed PDO length"},
      {0x06040043, "General parameter incompatibility reason"},
      {0x06040047, "General internal incompatibility in the device"},
      {0x06060000, "Access failed due to a hardware error"},
      {0x06070010, "Data type does not match, length of service parameter does not match"},
      {0x06070012, "Data type does not match, length of service parameter too high"},
      {0x06070013, "Data type does not match, length of service parameter too low"},
      {0x06090011, "Sub-index does not exist"},
      {0x06090030, "Invalid value for parameter (download only)"},
      {0x06090031, "Value of parameter written too high (download only)"},
      {0x06090032, "Value of parameter written too low (download only)"},
      {0x06090036, "Maximum value is less than minimum value"},
      {0x060A0023, "Resource not available: SDO connection"},
      {0x08000000, "General error"},
      {0x08000020, "Data cannot be transferred or stored to the application"},
      {0x08000021, "Data cannot be transferred or stored to the application because of local control"},
      {0x08000022, "Data cannot be transferred or stored to the application because of the present device state"},
      {0x08000023, "Object dictionary dynamic generation fails or no object dictionary is present"},
      {0x08000024, "No data available"},
  };
  ASSERT_EQ(std::size(expected), kSdoAbortCount);
  std::set<std::uint32_t> codes;
  for (std::size_t i = 0; i < kSdoAbortCount; ++i) {
    EXPECT_EQ(static_cast<std::uint32_t>(sdo_abort_table()[i].code), expected[i].code) << i;
    EXPECT_STREQ(sdo_abort_name(expected[i].code), expected[i].name);
    EXPECT_TRUE(is_known_sdo_abort(expected[i].code));
    codes.insert(expected[i].code);
  }
  EXPECT_EQ(codes.size(), kSdoAbortCount);  // no duplicates
  for (std::uint32_t bad : {0u, 0x05030001u, 0x06040044u, 0x06040045u, 0x06040046u, 0x08000025u, 0xFFFFFFFFu}) {
    EXPECT_FALSE(is_known_sdo_abort(bad));
    EXPECT_STREQ(sdo_abort_name(bad), "unknown SDO abort code");
  }
}
