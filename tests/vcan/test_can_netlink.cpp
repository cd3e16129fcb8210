// The rtnetlink messages of can_netlink.hpp (issue 20 item 2), without a CAN bus: the
// requests parsed back with the kernel header's own macros (NLMSG_*, RTA_*, IFLA_RTA) and
// each attribute's type, length and value checked, one request against a byte dump worked
// out by hand from the struct layouts, and the link parser on hand-built replies. Unlike
// test_socketcan_unit.cpp this test includes the Linux headers: the messages are kernel
// ABI, and the macros are the reference a reply is read with.
#include <gtest/gtest.h>
#include <linux/can/netlink.h>
#include <linux/if.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>

#include <array>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "lwrctl/hal/can/can_netlink.hpp"

using namespace lwrctl::hal::can::netlink;

// The kernel's NLMSG_* / RTA_* macros mix int and unsigned lengths.
#pragma GCC diagnostic ignored "-Wsign-conversion"

namespace {

using Bytes = std::vector<std::uint8_t>;

// One attribute as the test reads it back.
struct Attr {
  unsigned short type;
  std::size_t payload;  // RTA_PAYLOAD
  const std::uint8_t* data;
};
std::vector<Attr> attrs(rtattr* a, int len) {
  std::vector<Attr> out;
  for (; RTA_OK(a, len); a = RTA_NEXT(a, len))
    out.push_back({a->rta_type, static_cast<std::size_t>(RTA_PAYLOAD(a)),
                   static_cast<const std::uint8_t*>(RTA_DATA(a))});
  EXPECT_EQ(len, 0) << "bytes left after the last attribute";
  return out;
}
std::vector<Attr> nested(const Attr& a) {
  return attrs(reinterpret_cast<rtattr*>(const_cast<std::uint8_t*>(a.data)),
               static_cast<int>(a.payload));
}
can_bittiming bittiming_of(const Attr& a) {
  can_bittiming bt{};
  EXPECT_EQ(a.payload, sizeof bt);
  std::memcpy(&bt, a.data, sizeof bt);
  return bt;
}

// The message's header and ifinfomsg, checked; its top-level attributes.
struct Parsed {
  nlmsghdr h{};
  ifinfomsg ifi{};
  std::vector<Attr> top;
};
Parsed parse_request(std::array<std::uint8_t, kRequestBytes>& buf, std::size_t n) {
  Parsed p;
  auto* h = reinterpret_cast<nlmsghdr*>(buf.data());
  int len = static_cast<int>(n);
  EXPECT_TRUE(NLMSG_OK(h, len));
  EXPECT_EQ(h->nlmsg_len, n);
  p.h = *h;
  std::memcpy(&p.ifi, NLMSG_DATA(h), sizeof p.ifi);
  p.top = attrs(IFLA_RTA(reinterpret_cast<ifinfomsg*>(NLMSG_DATA(h))),
                static_cast<int>(IFLA_PAYLOAD(h)));
  h = NLMSG_NEXT(h, len);
  EXPECT_EQ(len, 0) << "one message";
  return p;
}
void expect_ifname(const Attr& a, const char* name) {
  EXPECT_EQ(a.type, IFLA_IFNAME);
  EXPECT_EQ(a.payload, std::strlen(name) + 1);
  EXPECT_STREQ(reinterpret_cast<const char*>(a.data), name);
}

struct BitTimingCase {
  const char* what;
  const char* ifname;
  BitTimingRequest r;
};

TEST(CanNetlinkEncode, BitTimingRequestsParseBackAttributeByAttribute) {
  const BitTimingCase cases[] = {
      {"fd 1M/5M, kernel's sample points", "can0", {1'000'000, 0, true, 5'000'000, 0}},
      {"fd 500k/2M, sample points given", "can1", {500'000, 875, true, 2'000'000, 750}},
      {"classic 1M", "can0", {1'000'000, 0, false, 0, 0}},
      {"classic 125k, 15-character name", "abcdefghijklmno", {125'000, 800, false, 0, 0}},
  };
  for (const BitTimingCase& c : cases) {
    SCOPED_TRACE(c.what);
    std::array<std::uint8_t, kRequestBytes> buf{};
    const std::size_t n = encode_set_bittiming(buf, 42, c.ifname, c.r);
    ASSERT_GT(n, 0u);
    const Parsed p = parse_request(buf, n);
    EXPECT_EQ(p.h.nlmsg_type, RTM_NEWLINK);
    EXPECT_EQ(p.h.nlmsg_flags, NLM_F_REQUEST | NLM_F_ACK);
    EXPECT_EQ(p.h.nlmsg_seq, 42u);
    EXPECT_EQ(p.h.nlmsg_pid, 0u);
    EXPECT_EQ(p.ifi.ifi_family, AF_UNSPEC);
    EXPECT_EQ(p.ifi.ifi_index, 0);
    EXPECT_EQ(p.ifi.ifi_flags, 0u);
    EXPECT_EQ(p.ifi.ifi_change, 0u);  // the link's state is not touched by this message
    ASSERT_EQ(p.top.size(), 2u);
    expect_ifname(p.top[0], c.ifname);
    EXPECT_EQ(p.top[1].type, IFLA_LINKINFO);
    const std::vector<Attr> info = nested(p.top[1]);
    ASSERT_EQ(info.size(), 2u);
    EXPECT_EQ(info[0].type, IFLA_INFO_KIND);
    EXPECT_EQ(std::string(reinterpret_cast<const char*>(info[0].data), info[0].payload), "can");
    EXPECT_EQ(info[1].type, IFLA_INFO_DATA);
    const std::vector<Attr> data = nested(info[1]);
    ASSERT_EQ(data.size(), c.r.fd ? 3u : 2u);
    EXPECT_EQ(data[0].type, IFLA_CAN_BITTIMING);
    const can_bittiming bt = bittiming_of(data[0]);
    EXPECT_EQ(bt.bitrate, c.r.bitrate);
    EXPECT_EQ(bt.sample_point, c.r.sample_point);
    // The rest for the kernel to compute (can_calc_bittiming needs them 0).
    EXPECT_EQ(bt.tq | bt.prop_seg | bt.phase_seg1 | bt.phase_seg2 | bt.sjw | bt.brp, 0u);
    std::size_t k = 1;
    if (c.r.fd) {
      EXPECT_EQ(data[1].type, IFLA_CAN_DATA_BITTIMING);
      const can_bittiming dbt = bittiming_of(data[1]);
      EXPECT_EQ(dbt.bitrate, c.r.data_bitrate);
      EXPECT_EQ(dbt.sample_point, c.r.data_sample_point);
      EXPECT_EQ(dbt.tq | dbt.prop_seg | dbt.phase_seg1 | dbt.phase_seg2 | dbt.sjw | dbt.brp, 0u);
      k = 2;
    }
    EXPECT_EQ(data[k].type, IFLA_CAN_CTRLMODE);
    ASSERT_EQ(data[k].payload, sizeof(can_ctrlmode));
    can_ctrlmode cm{};
    std::memcpy(&cm, data[k].data, sizeof cm);
    EXPECT_EQ(cm.mask, static_cast<std::uint32_t>(CAN_CTRLMODE_FD));
    EXPECT_EQ(cm.flags, c.r.fd ? static_cast<std::uint32_t>(CAN_CTRLMODE_FD) : 0u);
  }
}

TEST(CanNetlinkEncode, LinkUpDownAndGetLink) {
  for (const bool up : {false, true}) {
    SCOPED_TRACE(up ? "up" : "down");
    std::array<std::uint8_t, kRequestBytes> buf{};
    const std::size_t n = encode_set_up(buf, 3, "can1", up);
    ASSERT_GT(n, 0u);
    const Parsed p = parse_request(buf, n);
    EXPECT_EQ(p.h.nlmsg_type, RTM_NEWLINK);
    EXPECT_EQ(p.h.nlmsg_flags, NLM_F_REQUEST | NLM_F_ACK);
    EXPECT_EQ(p.ifi.ifi_change, static_cast<unsigned>(IFF_UP));
    EXPECT_EQ(p.ifi.ifi_flags, up ? static_cast<unsigned>(IFF_UP) : 0u);
    ASSERT_EQ(p.top.size(), 1u);
    expect_ifname(p.top[0], "can1");
  }
  std::array<std::uint8_t, kRequestBytes> buf{};
  const std::size_t n = encode_get_link(buf, 9, "vcan0");
  ASSERT_GT(n, 0u);
  const Parsed p = parse_request(buf, n);
  EXPECT_EQ(p.h.nlmsg_type, RTM_GETLINK);
  EXPECT_EQ(p.h.nlmsg_flags, NLM_F_REQUEST);  // the reply is the link, not an ACK
  EXPECT_EQ(p.h.nlmsg_seq, 9u);
  ASSERT_EQ(p.top.size(), 1u);
  expect_ifname(p.top[0], "vcan0");
}

TEST(CanNetlinkEncode, RefusesBadNamesAndShortBuffers) {
  std::array<std::uint8_t, kRequestBytes> buf{};
  const BitTimingRequest r{1'000'000, 0, true, 5'000'000, 0};
  EXPECT_EQ(encode_set_bittiming(buf, 1, "", r), 0u);
  EXPECT_EQ(encode_set_bittiming(buf, 1, nullptr, r), 0u);
  EXPECT_EQ(encode_set_bittiming(buf, 1, "abcdefghijklmnop", r), 0u);  // 16 > IFNAMSIZ - 1
  EXPECT_EQ(encode_set_up(buf, 1, "abcdefghijklmnop", true), 0u);
  EXPECT_EQ(encode_get_link(buf, 1, ""), 0u);
  const std::size_t full = encode_set_bittiming(buf, 1, "can0", r);
  ASSERT_GT(full, 0u);
  std::array<std::uint8_t, kRequestBytes> small{};
  EXPECT_EQ(encode_set_bittiming(std::span(small).first(full - 1), 1, "can0", r), 0u);
  EXPECT_EQ(encode_set_bittiming(std::span(small).first(full), 1, "can0", r), full);
}

// `ip link set can0 type can bitrate 1000000 sample-point 0.875 dbitrate 5000000 fd on`,
// byte by byte from the struct layouts (little-endian; every struct here is u32/u16/u8
// fields without holes; attributes padded to 4 bytes).
TEST(CanNetlinkEncode, FdRequestMatchesTheByteDumpWorkedOutByHand) {
  const std::vector<std::uint8_t> expected = {
      // nlmsghdr: len 144, type RTM_NEWLINK 16, flags REQUEST|ACK 0x05, seq 1, pid 0
      0x90, 0x00, 0x00, 0x00, 0x10, 0x00, 0x05, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      0x00,
      // ifinfomsg: family 0, pad, type 0, index 0, flags 0, change 0
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      0x00,
      // IFLA_IFNAME (3), len 9: "can0\0" + 3 bytes of padding
      0x09, 0x00, 0x03, 0x00, 'c', 'a', 'n', '0', 0x00, 0x00, 0x00, 0x00,
      // IFLA_LINKINFO (18), len 100
      0x64, 0x00, 0x12, 0x00,
      //   IFLA_INFO_KIND (1), len 7: "can" + 1 byte of padding
      0x07, 0x00, 0x01, 0x00, 'c', 'a', 'n', 0x00,
      //   IFLA_INFO_DATA (2), len 88
      0x58, 0x00, 0x02, 0x00,
      //     IFLA_CAN_BITTIMING (1), len 36: bitrate 1000000 = 0x0F4240, sample_point 875 =
      //     0x36B, tq, prop_seg, phase_seg1, phase_seg2, sjw, brp 0
      0x24, 0x00, 0x01, 0x00, 0x40, 0x42, 0x0F, 0x00, 0x6B, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00,
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      //     IFLA_CAN_DATA_BITTIMING (9), len 36: bitrate 5000000 = 0x4C4B40, the rest 0
      0x24, 0x00, 0x09, 0x00, 0x40, 0x4B, 0x4C, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
      //     IFLA_CAN_CTRLMODE (5), len 12: mask CAN_CTRLMODE_FD 0x20, flags 0x20
      0x0C, 0x00, 0x05, 0x00, 0x20, 0x00, 0x00, 0x00, 0x20, 0x00, 0x00, 0x00};
  ASSERT_EQ(expected.size(), 144u);
  std::array<std::uint8_t, kRequestBytes> buf{};
  const std::size_t n =
      encode_set_bittiming(buf, 1, "can0", BitTimingRequest{1'000'000, 875, true, 5'000'000, 0});
  ASSERT_EQ(n, expected.size());
  EXPECT_EQ(std::vector<std::uint8_t>(buf.begin(), buf.begin() + static_cast<long>(n)), expected);
}

// ---- replies, built by hand as the kernel's rtnl_fill_ifinfo / can_fill_info lay them out.

// rtattr + payload + padding to 4, allocated at its final size.
Bytes attr(unsigned short type, const void* p, std::size_t n) {
  Bytes b(RTA_SPACE(n), 0);
  const rtattr a{static_cast<unsigned short>(RTA_LENGTH(n)), type};
  std::memcpy(b.data(), &a, sizeof a);
  if (n > 0) std::memcpy(b.data() + RTA_LENGTH(0), p, n);
  return b;
}
Bytes attr(unsigned short type, const Bytes& payload) {
  return attr(type, payload.data(), payload.size());
}
Bytes cat(std::initializer_list<Bytes> parts) {
  Bytes b;
  for (const Bytes& p : parts) b.insert(b.end(), p.begin(), p.end());
  return b;
}
Bytes str(const char* s) { return Bytes(s, s + std::strlen(s) + 1); }
Bytes bittiming(std::uint32_t rate, std::uint32_t sp) {
  can_bittiming bt{};
  bt.bitrate = rate;
  bt.sample_point = sp;
  bt.tq = 25;  // what the kernel computed: the parser must not care
  bt.brp = 2;
  return Bytes(reinterpret_cast<std::uint8_t*>(&bt), reinterpret_cast<std::uint8_t*>(&bt + 1));
}
Bytes ctrlmode(std::uint32_t flags) {
  can_ctrlmode cm{0, flags};
  return Bytes(reinterpret_cast<std::uint8_t*>(&cm), reinterpret_cast<std::uint8_t*>(&cm + 1));
}
// nlmsghdr + `head` (padded) + `rest`, allocated at its final size.
Bytes message(std::uint16_t type, std::uint32_t seq, const void* head, std::size_t head_len,
              const Bytes& rest) {
  const std::size_t at = NLMSG_HDRLEN, rest_at = at + NLMSG_ALIGN(head_len);
  Bytes b(rest_at + rest.size(), 0);
  nlmsghdr h{};
  h.nlmsg_len = static_cast<std::uint32_t>(b.size());
  h.nlmsg_type = type;
  h.nlmsg_seq = seq;
  std::memcpy(b.data(), &h, sizeof h);
  std::memcpy(b.data() + at, head, head_len);
  if (!rest.empty()) std::memcpy(b.data() + rest_at, rest.data(), rest.size());
  return b;
}
Bytes newlink(std::uint32_t seq, int index, unsigned flags, const Bytes& attributes) {
  ifinfomsg ifi{};
  ifi.ifi_index = index;
  ifi.ifi_flags = flags;
  return message(RTM_NEWLINK, seq, &ifi, sizeof ifi, attributes);
}
Bytes error_msg(std::uint32_t seq, int err) {
  nlmsgerr e{};
  e.error = err;
  return message(NLMSG_ERROR, seq, &e, sizeof e, {});
}
// The other attributes a real reply has around the link info (name, MTU, statistics).
Bytes around(const Bytes& linkinfo) {
  const std::uint32_t mtu = 72;
  const std::array<std::uint8_t, 24> stats{};
  return cat({attr(IFLA_IFNAME, str("can0")), attr(IFLA_MTU, &mtu, sizeof mtu),
              attr(IFLA_STATS, stats.data(), stats.size()), linkinfo});
}
Bytes can_reply(std::uint32_t seq, const Bytes& data) {
  const std::uint32_t clock = 80'000'000;
  return newlink(
      seq, 4, IFF_UP | IFF_RUNNING,
      around(attr(
          IFLA_LINKINFO,
          cat({attr(IFLA_INFO_KIND, str("can")),
               attr(IFLA_INFO_DATA, cat({attr(IFLA_CAN_CLOCK, &clock, sizeof clock), data}))}))));
}

TEST(CanNetlinkParse, CanInterfaceWithBitTiming) {
  const Bytes reply = can_reply(5, cat({attr(IFLA_CAN_BITTIMING, bittiming(1'000'000, 750)),
                                        attr(IFLA_CAN_CTRLMODE, ctrlmode(CAN_CTRLMODE_FD)),
                                        attr(IFLA_CAN_DATA_BITTIMING, bittiming(5'000'000, 800))}));
  LinkInfo li;
  const Reply r = parse_link(reply, 5, li);
  ASSERT_EQ(r.status, ReplyStatus::kOk);
  EXPECT_EQ(li.ifindex, 4);
  EXPECT_TRUE(li.up);
  EXPECT_STREQ(li.kind.data(), "can");
  EXPECT_EQ(li.link_class(), LinkClass::kCan);
  EXPECT_TRUE(li.has_bittiming);
  EXPECT_EQ(li.bitrate, 1'000'000u);
  EXPECT_EQ(li.sample_point, 750u);
  EXPECT_TRUE(li.has_data_bittiming);
  EXPECT_EQ(li.data_bitrate, 5'000'000u);
  EXPECT_EQ(li.data_sample_point, 800u);
  EXPECT_TRUE(li.has_ctrlmode);
  EXPECT_TRUE(li.fd());
}

TEST(CanNetlinkParse, CanInterfaceNotConfiguredHasNoBitTiming) {
  // can_fill_info leaves IFLA_CAN_BITTIMING out while the bit rate is 0.
  const Bytes reply = can_reply(6, attr(IFLA_CAN_CTRLMODE, ctrlmode(0)));
  LinkInfo li;
  ASSERT_EQ(parse_link(reply, 6, li).status, ReplyStatus::kOk);
  EXPECT_EQ(li.link_class(), LinkClass::kCan);
  EXPECT_FALSE(li.has_bittiming);
  EXPECT_EQ(li.bitrate, 0u);
  EXPECT_FALSE(li.has_data_bittiming);
  EXPECT_TRUE(li.has_ctrlmode);
  EXPECT_FALSE(li.fd());
}

TEST(CanNetlinkParse, VirtualAndOtherKinds) {
  struct Case {
    const char* kind;
    LinkClass cls;
  };
  for (const Case c : {Case{"vcan", LinkClass::kVirtualCan}, Case{"vxcan", LinkClass::kVirtualCan},
                       Case{"dummy", LinkClass::kOther}, Case{"cannot", LinkClass::kOther}}) {
    SCOPED_TRACE(c.kind);
    const Bytes reply =
        newlink(7, 3, IFF_UP, around(attr(IFLA_LINKINFO, attr(IFLA_INFO_KIND, str(c.kind)))));
    LinkInfo li;
    ASSERT_EQ(parse_link(reply, 7, li).status, ReplyStatus::kOk);
    EXPECT_STREQ(li.kind.data(), c.kind);
    EXPECT_EQ(li.link_class(), c.cls);
    EXPECT_FALSE(li.has_bittiming);
  }
  // No IFLA_LINKINFO at all (an Ethernet device, the loopback): no kind.
  LinkInfo li;
  ASSERT_EQ(parse_link(newlink(8, 1, IFF_UP, around({})), 8, li).status, ReplyStatus::kOk);
  EXPECT_STREQ(li.kind.data(), "");
  EXPECT_EQ(li.link_class(), LinkClass::kOther);
}

TEST(CanNetlinkParse, KernelErrorsAndAcks) {
  LinkInfo li;
  Reply r = parse_link(error_msg(9, -ENODEV), 9, li);
  EXPECT_EQ(r.status, ReplyStatus::kKernelError);
  EXPECT_EQ(r.error, ENODEV);
  r = parse_ack(error_msg(9, -EPERM), 9);
  EXPECT_EQ(r.status, ReplyStatus::kKernelError);
  EXPECT_EQ(r.error, EPERM);
  r = parse_ack(error_msg(9, 0), 9);
  EXPECT_EQ(r.status, ReplyStatus::kOk);
  EXPECT_EQ(r.error, 0);
  // Another request's ACK first, then this one's.
  r = parse_ack(cat({error_msg(8, -EBUSY), error_msg(9, 0)}), 9);
  EXPECT_EQ(r.status, ReplyStatus::kOk);
  EXPECT_EQ(parse_ack(error_msg(8, 0), 9).status, ReplyStatus::kNoReply);
  // An ACK where the link was expected, a positive error: not what the kernel sends.
  EXPECT_EQ(parse_link(error_msg(9, 0), 9, li).status, ReplyStatus::kMalformed);
  EXPECT_EQ(parse_ack(error_msg(9, 5), 9).status, ReplyStatus::kMalformed);
}

TEST(CanNetlinkParse, TruncatedAndMalformedRepliesAreRejected) {
  const Bytes good = can_reply(5, cat({attr(IFLA_CAN_BITTIMING, bittiming(1'000'000, 750)),
                                       attr(IFLA_CAN_CTRLMODE, ctrlmode(CAN_CTRLMODE_FD))}));
  LinkInfo li;
  ASSERT_EQ(parse_link(good, 5, li).status, ReplyStatus::kOk);
  struct Case {
    const char* what;
    Bytes bytes;
  };
  Bytes cut = good;
  cut.resize(good.size() - 8);  // the datagram ends inside the message
  Bytes long_len = good;        // nlmsg_len beyond the datagram
  const std::uint32_t too_long = static_cast<std::uint32_t>(good.size() + 4);
  std::memcpy(long_len.data(), &too_long, sizeof too_long);
  Bytes short_len = good;  // nlmsg_len below the header
  const std::uint32_t tiny = 8;
  std::memcpy(short_len.data(), &tiny, sizeof tiny);
  Bytes no_ifinfo = newlink(5, 0, 0, {});
  no_ifinfo.resize(NLMSG_HDRLEN + 8);
  const std::uint32_t ni = static_cast<std::uint32_t>(no_ifinfo.size());
  std::memcpy(no_ifinfo.data(), &ni, sizeof ni);
  // An attribute whose rta_len runs past its container (the IFLA_INFO_DATA's last one).
  Bytes bt_short = bittiming(1'000'000, 750);
  bt_short.resize(sizeof(can_bittiming) - 4);
  Bytes overrun = attr(IFLA_CAN_CTRLMODE, ctrlmode(0));
  overrun[0] = static_cast<std::uint8_t>(overrun[0] + 8);
  Bytes zero_len = attr(IFLA_CAN_CTRLMODE, ctrlmode(0));
  zero_len[0] = 2;  // below sizeof(rtattr)
  Bytes err_cut = error_msg(5, -EPERM);
  err_cut.resize(err_cut.size() - 4);
  Bytes kind_no_nul = attr(IFLA_INFO_KIND, "can", 3);
  const Case cases[] = {
      {"datagram cut inside the message", cut},
      {"nlmsg_len beyond the datagram", long_len},
      {"nlmsg_len below the header", short_len},
      {"no room for the ifinfomsg", no_ifinfo},
      {"IFLA_CAN_BITTIMING shorter than struct can_bittiming",
       can_reply(5, attr(IFLA_CAN_BITTIMING, bt_short))},
      {"IFLA_CAN_DATA_BITTIMING shorter than struct can_bittiming",
       can_reply(5, attr(IFLA_CAN_DATA_BITTIMING, bt_short))},
      {"IFLA_CAN_CTRLMODE shorter than struct can_ctrlmode",
       can_reply(5, attr(IFLA_CAN_CTRLMODE, &tiny, sizeof tiny))},
      {"attribute past its container", can_reply(5, overrun)},
      {"attribute length below its header", can_reply(5, zero_len)},
      {"IFLA_INFO_KIND without its NUL",
       newlink(5, 3, 0, around(attr(IFLA_LINKINFO, cat({kind_no_nul}))))},
      {"IFLA_INFO_KIND longer than 15 characters",
       newlink(5, 3, 0,
               around(attr(IFLA_LINKINFO, attr(IFLA_INFO_KIND, str("0123456789abcdef")))))},
      {"two stray bytes after the message", cat({good, Bytes{0, 0}})},
      {"error message cut short", err_cut},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    LinkInfo out;
    EXPECT_EQ(parse_link(c.bytes, 5, out).status, ReplyStatus::kMalformed);
  }
}

TEST(CanNetlinkParse, OtherRequestsRepliesAreSkipped) {
  LinkInfo li;
  const Bytes other = can_reply(4, attr(IFLA_CAN_BITTIMING, bittiming(250'000, 875)));
  EXPECT_EQ(parse_link(other, 5, li).status, ReplyStatus::kNoReply);
  const Bytes both = cat({other, can_reply(5, attr(IFLA_CAN_BITTIMING, bittiming(500'000, 875)))});
  ASSERT_EQ(parse_link(both, 5, li).status, ReplyStatus::kOk);
  EXPECT_EQ(li.bitrate, 500'000u);
}

}  // namespace
