#pragma once
// A CAN interface's bit timing and FD mode over rtnetlink (issue 20 item 2), as iproute2's
// `ip link set can0 type can bitrate 1000000 dbitrate 5000000 fd on` and `ip -details link
// show can0` do it, without shelling out: RTM_NEWLINK with IFLA_LINKINFO { IFLA_INFO_KIND
// "can", IFLA_INFO_DATA { IFLA_CAN_BITTIMING, IFLA_CAN_DATA_BITTIMING, IFLA_CAN_CTRLMODE } }
// (only the bit rate and the sample point are given: the kernel's can_calc_bittiming
// computes the segments), the link taken down before and up after (the kernel refuses
// bit timing on a running interface with EBUSY), and RTM_GETLINK to read back the
// interface's kind ("can", "vcan", "vxcan", ...) and its timing.
//
// Start-up code, not the cyclic path; still no heap: the messages are built into and
// parsed from caller-provided fixed buffers, so the encoders and parsers are pure and the
// unit tests check their bytes (tests/vcan/test_can_netlink.cpp). Like socketcan_port.hpp
// this header is plain C++: <linux/rtnetlink.h> and <linux/can/netlink.h> are included by
// the .cpp only. Errors are errno values (0 = success), as the kernel's NLMSG_ERROR says.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace lwrctl::hal::can::netlink {

// What to set on one interface. Sample points in tenths of a percent (875 = 87.5 %), as
// struct can_bittiming has them; 0 leaves the choice to the kernel (CiA 301's default).
struct BitTimingRequest {
  std::uint32_t bitrate{0};
  std::uint32_t sample_point{0};
  bool fd{false};                 // CAN_CTRLMODE_FD on (true) or off
  std::uint32_t data_bitrate{0};  // FD only: IFLA_CAN_DATA_BITTIMING
  std::uint32_t data_sample_point{0};
};

// How an interface's kind is treated: "can" has bit timing; "vcan" and "vxcan" (virtual)
// have none; anything else is not a CAN interface.
enum class LinkClass : std::uint8_t { kCan, kVirtualCan, kOther };

// An interface read back (RTM_GETLINK). The has_* flags say whether the kernel sent the
// attribute: it sends IFLA_CAN_BITTIMING / IFLA_CAN_DATA_BITTIMING only once a bit rate
// is set.
struct LinkInfo {
  std::int32_t ifindex{0};
  bool up{false};               // IFF_UP
  std::array<char, 16> kind{};  // IFLA_INFO_KIND, NUL-terminated; "" when none
  bool has_bittiming{false};
  std::uint32_t bitrate{0}, sample_point{0};
  bool has_data_bittiming{false};
  std::uint32_t data_bitrate{0}, data_sample_point{0};
  bool has_ctrlmode{false};
  std::uint32_t ctrlmode{0};  // can_ctrlmode::flags
  [[nodiscard]] LinkClass link_class() const;
  [[nodiscard]] bool fd() const;  // CAN_CTRLMODE_FD in ctrlmode
};

// The buffer size that holds every message built here (the longest, the bit timing
// request, is 152 bytes with a 15-character name).
inline constexpr std::size_t kRequestBytes = 256;

// Builders: the message into `buf`, its length; 0 when the name is empty or longer than
// IFNAMSIZ - 1 (15) characters, or `buf` is too short. Every request asks for an ACK
// (NLM_F_REQUEST | NLM_F_ACK) except the RTM_GETLINK, whose reply is the link itself.
// The interface is named by IFLA_IFNAME (ifi_index 0), so no index lookup races a rename.
[[nodiscard]] std::size_t encode_set_bittiming(std::span<std::uint8_t> buf, std::uint32_t seq,
                                               const char* ifname, const BitTimingRequest& r);
// RTM_NEWLINK with ifi_change = IFF_UP and ifi_flags = IFF_UP (up) or 0 (down).
[[nodiscard]] std::size_t encode_set_up(std::span<std::uint8_t> buf, std::uint32_t seq,
                                        const char* ifname, bool up);
[[nodiscard]] std::size_t encode_get_link(std::span<std::uint8_t> buf, std::uint32_t seq,
                                          const char* ifname);

enum class ReplyStatus : std::uint8_t {
  kOk,           // an ACK (NLMSG_ERROR with error 0), or the link was parsed
  kKernelError,  // NLMSG_ERROR with an error: `error` is its errno
  kMalformed,    // a length or an attribute does not fit, or a required one is missing
  kNoReply,      // no message with this sequence number in the buffer
};
struct Reply {
  ReplyStatus status{ReplyStatus::kNoReply};
  int error{0};  // positive errno for kKernelError
};
// The ACK of request `seq` in the bytes received.
[[nodiscard]] Reply parse_ack(std::span<const std::uint8_t> bytes, std::uint32_t seq);
// The RTM_NEWLINK reply to RTM_GETLINK `seq` into `out` (or the NLMSG_ERROR). Strict:
// every nlmsghdr and rtattr length must fit its container, IFLA_INFO_KIND must be a
// NUL-terminated string, IFLA_CAN_BITTIMING / IFLA_CAN_DATA_BITTIMING at least a struct
// can_bittiming, IFLA_CAN_CTRLMODE at least a struct can_ctrlmode; else kMalformed.
[[nodiscard]] Reply parse_link(std::span<const std::uint8_t> bytes, std::uint32_t seq,
                               LinkInfo& out);

// A NETLINK_ROUTE socket doing one request at a time (errno results, 0 = success).
class RtNetlink {
 public:
  RtNetlink() = default;
  RtNetlink(const RtNetlink&) = delete;
  RtNetlink& operator=(const RtNetlink&) = delete;
  ~RtNetlink();
  [[nodiscard]] int open();
  void close();
  // RTM_GETLINK: the interface's kind and timing.
  [[nodiscard]] int get_link(const char* ifname, LinkInfo& out);
  // Link down, the bit timing and FD mode, link up; each step's ACK read. Needs
  // CAP_NET_ADMIN (EPERM otherwise). On an error the steps after it are not sent.
  [[nodiscard]] int set_bittiming(const char* ifname, const BitTimingRequest& r);
  [[nodiscard]] int set_up(const char* ifname, bool up);

 private:
  // Sends buf[0, n) and receives into rx_ until the reply to `seq`.
  int transact(std::size_t n, std::uint32_t seq, bool link_reply, LinkInfo* out);
  int fd_{-1};
  std::uint32_t seq_{1};
  std::array<std::uint8_t, kRequestBytes> tx_{};
  // A link reply carries the statistics and, for "can", the bit timing constants: a few
  // kB. 32 kB as iproute2's receive buffer.
  std::array<std::uint8_t, 32768> rx_{};
};

}  // namespace lwrctl::hal::can::netlink
