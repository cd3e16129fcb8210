// CiA 301 PDO codec (mapping tables, LE bit packing), the SDO configuration step list,
// and EMCY decoding / classes / consumer.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <random>

#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::cia301;
using lwrctl::hal::can::Frame;

namespace {
// RPDO of a CST drive: controlword (0x6040, 16 bit) + target torque (0x6071, 16 bit).
PdoMapping rpdo_cst() {
  PdoMapping m{};
  m.entries[0] = {0x6040, 0, 16};
  m.entries[1] = {0x6071, 0, 16};
  m.count = 2;
  return m;
}
// TPDO: statusword 16 + position actual 32 + torque actual 16 = 64 bits.
PdoMapping tpdo_cst() {
  PdoMapping m{};
  m.entries[0] = {0x6041, 0, 16};
  m.entries[1] = {0x6064, 0, 32};
  m.entries[2] = {0x6077, 0, 16};
  m.count = 3;
  return m;
}
}  // namespace

TEST(Pdo, MappingWord) {
  EXPECT_EQ(mapping_word({0x6071, 0x00, 16}), 0x60710010u);
  const PdoEntry e = mapping_entry(0x60640020u);
  EXPECT_EQ(e.index, 0x6064);
  EXPECT_EQ(e.sub, 0);
  EXPECT_EQ(e.bits, 32);
}

TEST(Pdo, EncodeIsLittleEndianInMappingOrder) {
  Frame f{};
  const std::array<std::uint64_t, 2> v = {0x000F, static_cast<std::uint64_t>(std::int64_t{-500})};
  ASSERT_EQ(encode_pdo(rpdo_cst(), 0x205, v, f), Status::kOk);
  EXPECT_EQ(f.id, 0x205u);
  ASSERT_EQ(f.len, 4);
  EXPECT_EQ(f.data[0], 0x0F);
  EXPECT_EQ(f.data[1], 0x00);
  EXPECT_EQ(f.data[2], 0x0C);  // -500 = 0xFE0C
  EXPECT_EQ(f.data[3], 0xFE);
  std::array<std::uint64_t, 2> back{};
  ASSERT_EQ(decode_pdo(rpdo_cst(), 0x205, f, back), Status::kOk);
  EXPECT_EQ(back[0], 0x000Fu);
  EXPECT_EQ(sign_extend(back[1], 16), -500);
}

TEST(Pdo, BitGranularMappingRoundTripsRandomValues) {
  PdoMapping m{};
  const std::uint8_t bits[] = {1, 3, 7, 9, 12, 5, 11, 16};  // 64 bits total
  for (std::size_t i = 0; i < 8; ++i) m.entries[i] = {static_cast<std::uint16_t>(0x2000 + i), 0, bits[i]};
  m.count = 8;
  ASSERT_EQ(validate(m), Status::kOk);
  EXPECT_EQ(pdo_length(m), 8u);
  std::mt19937_64 rng(42);
  for (int it = 0; it < 2000; ++it) {
    std::array<std::uint64_t, 8> v{}, back{};
    for (auto& x : v) x = rng();
    Frame f{};
    ASSERT_EQ(encode_pdo(m, 0x181, v, f), Status::kOk);
    ASSERT_EQ(decode_pdo(m, 0x181, f, back), Status::kOk);
    for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(back[i], v[i] & ((1ull << bits[i]) - 1u));
  }
  // one 64-bit entry
  PdoMapping one{};
  one.entries[0] = {0x2000, 1, 64};
  one.count = 1;
  Frame f{};
  const std::array<std::uint64_t, 1> v = {0x0123456789ABCDEFull};
  ASSERT_EQ(encode_pdo(one, 0x181, v, f), Status::kOk);
  EXPECT_EQ(f.data[0], 0xEF);
  EXPECT_EQ(f.data[7], 0x01);
}

TEST(Pdo, SignExtend) {
  EXPECT_EQ(sign_extend(0xFFFF, 16), -1);
  EXPECT_EQ(sign_extend(0x7FFF, 16), 32767);
  EXPECT_EQ(sign_extend(0x8000, 16), -32768);
  EXPECT_EQ(sign_extend(0x80000000u, 32), INT32_MIN);
  EXPECT_EQ(sign_extend(0x1, 1), -1);
  EXPECT_EQ(sign_extend(0x1FFFF, 16), -1);  // bits above are ignored
  EXPECT_EQ(sign_extend(5, 0), 0);
}

TEST(Pdo, MalformedFramesAndMappings) {
  std::array<std::uint64_t, 3> v{};
  Frame f{};
  f.id = 0x185;
  f.len = 7;
  EXPECT_EQ(decode_pdo(tpdo_cst(), 0x185, f, v), Status::kTooShort);
  f.len = 8;
  EXPECT_EQ(decode_pdo(tpdo_cst(), 0x185, f, v), Status::kOk);
  EXPECT_EQ(decode_pdo(tpdo_cst(), 0x186, f, v), Status::kWrongCobId);
  f.id = 0x205;
  f.len = 5;
  EXPECT_EQ(decode_pdo(rpdo_cst(), 0x205, f, v), Status::kTooLong);
  f.flags = can::flag::kRtr;
  EXPECT_EQ(decode_pdo(rpdo_cst(), 0x205, f, v), Status::kWrongCobId);
  std::array<std::uint64_t, 1> few{};
  EXPECT_EQ(decode_pdo(tpdo_cst(), 0x185, f, few), Status::kInvalidArgument);
  PdoMapping bad = tpdo_cst();
  bad.entries[2].bits = 17;  // 65 bits
  EXPECT_EQ(validate(bad), Status::kInvalidArgument);
  EXPECT_EQ(encode_pdo(bad, 0x185, v, f), Status::kInvalidArgument);
  bad = tpdo_cst();
  bad.entries[0].bits = 0;
  EXPECT_EQ(validate(bad), Status::kInvalidArgument);
  bad.count = 9;
  EXPECT_EQ(validate(bad), Status::kInvalidArgument);
  EXPECT_EQ(encode_pdo(tpdo_cst(), 0x800, v, f), Status::kInvalidArgument);
  PdoMapping empty{};
  ASSERT_EQ(encode_pdo(empty, 0x185, {}, f), Status::kOk);
  EXPECT_EQ(f.len, 0);
}

TEST(Pdo, ConfigurationStepList) {
  PdoConfig cfg{};
  cfg.direction = PdoDirection::kTpdo;
  cfg.number = 1;
  cfg.cob_id = 0x185;
  cfg.transmission_type = 1;
  cfg.mapping = tpdo_cst();
  std::array<SdoWrite, kMaxPdoConfigSteps> steps{};
  std::size_t n = 0;
  ASSERT_EQ(pdo_config_steps(cfg, steps, n), Status::kOk);
  const SdoWrite expected[] = {
      {0x1800, 1, 0xC0000185u, 4},  // invalid (bit 31) + no RTR (bit 30)
      {0x1800, 2, 1, 1},            // transmission type: every SYNC
      {0x1A00, 0, 0, 1},            // mapping off
      {0x1A00, 1, 0x60410010u, 4},
      {0x1A00, 2, 0x60640020u, 4},
      {0x1A00, 3, 0x60770010u, 4},
      {0x1A00, 0, 3, 1},            // mapping on with 3 entries
      {0x1800, 1, 0x40000185u, 4},  // valid
  };
  ASSERT_EQ(n, std::size(expected));
  for (std::size_t i = 0; i < n; ++i) {
    EXPECT_EQ(steps[i].index, expected[i].index) << i;
    EXPECT_EQ(steps[i].sub, expected[i].sub) << i;
    EXPECT_EQ(steps[i].value, expected[i].value) << i;
    EXPECT_EQ(steps[i].size, expected[i].size) << i;
  }
  cfg.direction = PdoDirection::kRpdo;
  cfg.number = 4;
  cfg.cob_id = 0x505;
  cfg.mapping = rpdo_cst();
  ASSERT_EQ(pdo_config_steps(cfg, steps, n), Status::kOk);
  EXPECT_EQ(steps[0].index, 0x1403);
  EXPECT_EQ(steps[0].value, 0x80000505u);
  EXPECT_EQ(steps[2].index, 0x1603);
  EXPECT_EQ(steps[n - 1].value, 0x505u);
  // bad inputs
  std::array<SdoWrite, 3> few{};
  EXPECT_EQ(pdo_config_steps(cfg, few, n), Status::kNoSpace);
  EXPECT_EQ(n, 0u);
  PdoConfig b = cfg;
  b.number = 0;
  EXPECT_EQ(pdo_config_steps(b, steps, n), Status::kInvalidArgument);
  b = cfg;
  b.number = 513;
  EXPECT_EQ(pdo_config_steps(b, steps, n), Status::kInvalidArgument);
  b = cfg;
  b.cob_id = 0x800;
  EXPECT_EQ(pdo_config_steps(b, steps, n), Status::kInvalidArgument);
  for (int tt = 0; tt < 256; ++tt) {
    b = cfg;
    b.transmission_type = static_cast<std::uint8_t>(tt);
    const bool ok = tt <= 240 || tt >= 252;
    EXPECT_EQ(pdo_config_steps(b, steps, n) == Status::kOk, ok) << tt;
  }
}

TEST(Emcy, DecodeAndEncode) {
  Emcy e{};
  e.node = 7;
  e.code = 0x4210;
  e.error_register = error_register::kGeneric | error_register::kTemperature;
  e.manufacturer = {1, 2, 3, 4, 5};
  Frame f{};
  ASSERT_EQ(encode_emcy(e, f), Status::kOk);
  EXPECT_EQ(f.id, 0x087u);
  EXPECT_EQ(f.data[0], 0x10);
  EXPECT_EQ(f.data[1], 0x42);
  Emcy d{};
  ASSERT_EQ(decode_emcy(f, d), Status::kOk);
  EXPECT_EQ(d.node, 7);
  EXPECT_EQ(d.code, 0x4210);
  EXPECT_EQ(d.error_register, 0x09);
  EXPECT_EQ(d.manufacturer[4], 5);
  EXPECT_EQ(emcy_class(d.code), EmcyClass::kTemperature);
  f.len = 7;
  EXPECT_EQ(decode_emcy(f, d), Status::kTooShort);
  f.len = 9;  // classic frames stop at 8; an FD-length frame is also wrong
  f.flags = can::flag::kFd;
  EXPECT_EQ(decode_emcy(f, d), Status::kWrongCobId);
  f = Frame{};
  f.id = 0x080;  // SYNC, not EMCY
  f.len = 8;
  EXPECT_EQ(decode_emcy(f, d), Status::kWrongCobId);
  f.id = 0x100;
  EXPECT_EQ(decode_emcy(f, d), Status::kWrongCobId);
  f.id = 0x0FF;
  EXPECT_EQ(decode_emcy(f, d), Status::kOk);
  EXPECT_EQ(d.node, 127);
  e.node = 0;
  EXPECT_EQ(encode_emcy(e, f), Status::kInvalidArgument);
}

TEST(Emcy, EveryErrorCodeHasExactlyItsClass) {
  std::array<std::uint32_t, 15> per_class{};
  for (std::uint32_t c = 0; c <= 0xFFFF; ++c) {
    const auto code = static_cast<std::uint16_t>(c);
    const EmcyClass k = emcy_class(code);
    ++per_class[static_cast<std::size_t>(k)];
    EXPECT_STRNE(emcy_code_name(code), nullptr);
    EmcyClass expected = EmcyClass::kUnknown;
    const unsigned hi = c >> 8;
    switch (c >> 12) {
      case 0x2: expected = EmcyClass::kCurrent; break;
      case 0x3: expected = EmcyClass::kVoltage; break;
      case 0x4: expected = EmcyClass::kTemperature; break;
      case 0x6: expected = EmcyClass::kDeviceSoftware; break;
      case 0x8: expected = hi == 0x81 ? EmcyClass::kCommunication : hi == 0x82 ? EmcyClass::kProtocol : EmcyClass::kMonitoring; break;
      default: break;
    }
    if (hi == 0x00) expected = EmcyClass::kNoError;
    if (hi == 0x10) expected = EmcyClass::kGeneric;
    if (hi == 0x50) expected = EmcyClass::kDeviceHardware;
    if (hi == 0x70) expected = EmcyClass::kAdditionalModules;
    if (hi == 0x90) expected = EmcyClass::kExternal;
    if (hi == 0xF0) expected = EmcyClass::kAdditionalFunctions;
    if (hi == 0xFF) expected = EmcyClass::kDeviceSpecific;
    ASSERT_EQ(k, expected) << std::hex << c;
  }
  EXPECT_EQ(per_class[static_cast<std::size_t>(EmcyClass::kCurrent)], 4096u);
  EXPECT_EQ(per_class[static_cast<std::size_t>(EmcyClass::kMonitoring)], 4096u - 512u);
  EXPECT_EQ(per_class[static_cast<std::size_t>(EmcyClass::kDeviceSpecific)], 256u);
  EXPECT_STREQ(emcy_code_name(0x8130), "Life guard error or heartbeat error");
  EXPECT_STREQ(emcy_code_name(0x8210), "PDO not processed due to length error");
  EXPECT_STREQ(emcy_code_name(0x2310), "current");
  EXPECT_STREQ(emcy_code_name(0xFF01), "device specific");
  EXPECT_STREQ(emcy_code_name(0xA000), "unknown error class");
}

TEST(Emcy, ConsumerKeepsTheLastPerNode) {
  EmcyConsumer c;
  Frame f{};
  Emcy e{};
  e.node = 3;
  e.code = 0x3210;
  ASSERT_EQ(encode_emcy(e, f), Status::kOk);
  ASSERT_EQ(c.on_frame(f), Status::kOk);
  EXPECT_TRUE(c.in_error(3));
  EXPECT_EQ(c.last(3).code, 0x3210);
  e.code = 0x0000;  // error reset
  ASSERT_EQ(encode_emcy(e, f), Status::kOk);
  ASSERT_EQ(c.on_frame(f), Status::kOk);
  EXPECT_FALSE(c.in_error(3));
  EXPECT_EQ(c.count(3), 2u);
  f.len = 3;
  EXPECT_EQ(c.on_frame(f), Status::kTooShort);
  EXPECT_EQ(c.rejected(), 1u);
  f.id = 0x183;
  EXPECT_EQ(c.on_frame(f), Status::kWrongCobId);
  EXPECT_EQ(c.rejected(), 1u);  // not an EMCY: not counted as rejected
  EXPECT_EQ(c.count(200), 0u);
  EXPECT_FALSE(c.in_error(200));
}
