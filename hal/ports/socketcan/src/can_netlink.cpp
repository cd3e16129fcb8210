#include "lwrctl/hal/can/can_netlink.hpp"

#include <linux/can/netlink.h>
#include <linux/if.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace lwrctl::hal::can::netlink {

namespace {

constexpr char kKindCan[] = "can";
constexpr std::uint32_t kIffUp = IFF_UP;  // an enumerator in <linux/if.h>
// NLMSG_HDRLEN is an int in the header: the same value as a size_t.
constexpr std::size_t kNlHdr = NLMSG_ALIGN(sizeof(nlmsghdr));

// Appends netlink attributes to a fixed buffer; `ok` turns false for good once one does
// not fit (the caller then returns 0).
struct Writer {
  std::span<std::uint8_t> buf;
  std::size_t len{0};
  bool ok{true};

  std::size_t reserve(std::size_t n) {
    const std::size_t at = len;
    if (!ok || buf.size() < len || buf.size() - len < n) {
      ok = false;
      return 0;
    }
    std::memset(buf.data() + at, 0, n);  // padding and reserved fields are zero
    len += n;
    return at;
  }
  // An attribute of `n` payload bytes, padded to RTA_ALIGNTO; returns its offset.
  std::size_t attr(std::uint16_t type, const void* data, std::size_t n) {
    const std::size_t at = reserve(RTA_SPACE(n));
    if (!ok) return 0;
    rtattr a{};
    a.rta_len = static_cast<std::uint16_t>(RTA_LENGTH(n));
    a.rta_type = type;
    std::memcpy(buf.data() + at, &a, sizeof a);
    if (n > 0) std::memcpy(buf.data() + at + RTA_LENGTH(0), data, n);
    return at;
  }
  // A nested attribute: opened empty, its length set at close (as iproute2's
  // addattr_nest / addattr_nest_end; NLA_F_NESTED is not set, as iproute2 does not).
  std::size_t nest_begin(std::uint16_t type) { return attr(type, nullptr, 0); }
  void nest_end(std::size_t at) {
    if (!ok) return;
    const std::uint16_t n = static_cast<std::uint16_t>(len - at);
    std::memcpy(buf.data() + at + offsetof(rtattr, rta_len), &n, sizeof n);
  }
};

bool name_ok(const char* ifname) {
  return ifname != nullptr && ifname[0] != '\0' && std::strlen(ifname) < IFNAMSIZ;
}

// nlmsghdr + ifinfomsg + IFLA_IFNAME; the caller adds attributes and calls finish().
Writer begin_link(std::span<std::uint8_t> buf, std::uint16_t type, std::uint16_t flags,
                  std::uint32_t seq, const char* ifname, std::uint32_t ifi_flags,
                  std::uint32_t ifi_change) {
  Writer w{buf};
  const std::size_t h = w.reserve(kNlHdr);
  const std::size_t i = w.reserve(NLMSG_ALIGN(sizeof(ifinfomsg)));
  if (!w.ok) return w;
  nlmsghdr nh{};
  nh.nlmsg_type = type;
  nh.nlmsg_flags = flags;
  nh.nlmsg_seq = seq;
  nh.nlmsg_pid = 0;  // to the kernel
  std::memcpy(buf.data() + h, &nh, sizeof nh);
  ifinfomsg ifi{};
  ifi.ifi_family = AF_UNSPEC;
  ifi.ifi_index = 0;  // named by IFLA_IFNAME
  ifi.ifi_flags = ifi_flags;
  ifi.ifi_change = ifi_change;
  std::memcpy(buf.data() + i, &ifi, sizeof ifi);
  w.attr(IFLA_IFNAME, ifname, std::strlen(ifname) + 1);
  return w;
}

std::size_t finish(Writer& w) {
  if (!w.ok) return 0;
  const std::uint32_t n = static_cast<std::uint32_t>(w.len);
  std::memcpy(w.buf.data() + offsetof(nlmsghdr, nlmsg_len), &n, sizeof n);
  return w.len;
}

// The attributes in [p, p + n): calls f(type, payload, payload_len) for each; false when
// an attribute's length is below the header or beyond the bytes left (truncated).
template <class F>
bool for_each_attr(const std::uint8_t* p, std::size_t n, F&& f) {
  std::size_t at = 0;
  while (n - at >= sizeof(rtattr)) {
    rtattr a{};
    std::memcpy(&a, p + at, sizeof a);
    if (a.rta_len < sizeof(rtattr) || a.rta_len > n - at) return false;
    if (!f(static_cast<std::uint16_t>(a.rta_type & NLA_TYPE_MASK), p + at + RTA_LENGTH(0),
           static_cast<std::size_t>(a.rta_len) - RTA_LENGTH(0)))
      return false;
    const std::size_t step = RTA_ALIGN(a.rta_len);
    at = step > n - at ? n : at + step;  // the last attribute's padding may be cut off
  }
  return at == n;  // 1-3 bytes left: not an attribute
}

bool read_bittiming(const std::uint8_t* p, std::size_t n, std::uint32_t& rate, std::uint32_t& sp) {
  if (n < sizeof(can_bittiming)) return false;
  can_bittiming bt{};
  std::memcpy(&bt, p, sizeof bt);
  rate = bt.bitrate;
  sp = bt.sample_point;
  return true;
}

bool parse_can_data(const std::uint8_t* p, std::size_t n, LinkInfo& out) {
  return for_each_attr(p, n, [&](std::uint16_t type, const std::uint8_t* d, std::size_t len) {
    switch (type) {
      case IFLA_CAN_BITTIMING:
        out.has_bittiming = true;
        return read_bittiming(d, len, out.bitrate, out.sample_point);
      case IFLA_CAN_DATA_BITTIMING:
        out.has_data_bittiming = true;
        return read_bittiming(d, len, out.data_bitrate, out.data_sample_point);
      case IFLA_CAN_CTRLMODE: {
        if (len < sizeof(can_ctrlmode)) return false;
        can_ctrlmode cm{};
        std::memcpy(&cm, d, sizeof cm);
        out.has_ctrlmode = true;
        out.ctrlmode = cm.flags;
        return true;
      }
      default:
        return true;  // the constants, clock, state, counters: not needed here
    }
  });
}

bool parse_linkinfo(const std::uint8_t* p, std::size_t n, LinkInfo& out) {
  // IFLA_INFO_KIND comes before IFLA_INFO_DATA in the kernel's replies, but the data's
  // meaning depends on the kind: remember where it is and parse it after.
  const std::uint8_t* data = nullptr;
  std::size_t data_len = 0;
  const bool ok =
      for_each_attr(p, n, [&](std::uint16_t type, const std::uint8_t* d, std::size_t len) {
        if (type == IFLA_INFO_KIND) {
          // A NUL-terminated name that fits LinkInfo::kind.
          const void* nul = std::memchr(d, '\0', len);
          if (nul == nullptr) return false;
          const std::size_t k = static_cast<std::size_t>(static_cast<const std::uint8_t*>(nul) - d);
          if (k >= out.kind.size()) return false;
          std::memcpy(out.kind.data(), d, k + 1);
        } else if (type == IFLA_INFO_DATA) {
          data = d;
          data_len = len;
        }
        return true;
      });
  if (!ok) return false;
  if (data != nullptr && std::strcmp(out.kind.data(), kKindCan) == 0)
    return parse_can_data(data, data_len, out);
  return true;
}

// The messages in `bytes`: f(header, payload, payload_len) for each, all of them (the
// whole datagram is checked); false when a length does not fit.
template <class F>
bool for_each_msg(std::span<const std::uint8_t> bytes, F&& f) {
  std::size_t at = 0;
  while (bytes.size() - at >= kNlHdr) {
    nlmsghdr h{};
    std::memcpy(&h, bytes.data() + at, sizeof h);
    if (h.nlmsg_len < kNlHdr || h.nlmsg_len > bytes.size() - at) return false;
    f(h, bytes.data() + at + kNlHdr, h.nlmsg_len - kNlHdr);
    const std::size_t step = NLMSG_ALIGN(h.nlmsg_len);
    at = step > bytes.size() - at ? bytes.size() : at + step;
  }
  return at == bytes.size();
}

// NLMSG_ERROR's payload: the error (negative errno, 0 for an ACK).
bool read_error(const std::uint8_t* p, std::size_t n, Reply& r) {
  if (n < sizeof(nlmsgerr)) return false;
  nlmsgerr e{};
  std::memcpy(&e, p, sizeof e);
  if (e.error > 0) return false;  // the kernel sends 0 or -errno
  r.status = e.error == 0 ? ReplyStatus::kOk : ReplyStatus::kKernelError;
  r.error = -e.error;
  return true;
}

Reply parse(std::span<const std::uint8_t> bytes, std::uint32_t seq, LinkInfo* out) {
  Reply r;
  bool bad = false, done = false;
  const bool ok = for_each_msg(bytes, [&](const nlmsghdr& h, const std::uint8_t* p, std::size_t n) {
    if (done || h.nlmsg_seq != seq) return;  // another request's (not expected): skip
    if (h.nlmsg_type == NLMSG_ERROR) {
      done = true;
      if (!read_error(p, n, r)) bad = true;
      if (out != nullptr && r.status == ReplyStatus::kOk) bad = true;  // a link was expected
      return;
    }
    if (out == nullptr || h.nlmsg_type != RTM_NEWLINK) return;  // NLMSG_DONE, ...
    done = true;
    if (n < NLMSG_ALIGN(sizeof(ifinfomsg))) {
      bad = true;
      return;
    }
    ifinfomsg ifi{};
    std::memcpy(&ifi, p, sizeof ifi);
    LinkInfo li;
    li.ifindex = ifi.ifi_index;
    li.up = (ifi.ifi_flags & IFF_UP) != 0;
    const std::uint8_t* a = p + NLMSG_ALIGN(sizeof(ifinfomsg));
    const std::size_t an = n - NLMSG_ALIGN(sizeof(ifinfomsg));
    bool info_ok = true;
    if (!for_each_attr(a, an, [&](std::uint16_t type, const std::uint8_t* d, std::size_t len) {
          if (type == IFLA_LINKINFO) info_ok = parse_linkinfo(d, len, li);
          return info_ok;
        })) {
      bad = true;
      return;
    }
    *out = li;
    r.status = ReplyStatus::kOk;
  });
  if (!ok || bad) return Reply{ReplyStatus::kMalformed, 0};
  return r;
}

}  // namespace

LinkClass LinkInfo::link_class() const {
  if (std::strcmp(kind.data(), kKindCan) == 0) return LinkClass::kCan;
  if (std::strcmp(kind.data(), "vcan") == 0 || std::strcmp(kind.data(), "vxcan") == 0)
    return LinkClass::kVirtualCan;
  return LinkClass::kOther;
}

bool LinkInfo::fd() const { return (ctrlmode & CAN_CTRLMODE_FD) != 0; }

std::size_t encode_set_bittiming(std::span<std::uint8_t> buf, std::uint32_t seq, const char* ifname,
                                 const BitTimingRequest& r) {
  if (!name_ok(ifname)) return 0;
  Writer w = begin_link(buf, RTM_NEWLINK, NLM_F_REQUEST | NLM_F_ACK, seq, ifname, 0, 0);
  const std::size_t info = w.nest_begin(IFLA_LINKINFO);
  w.attr(IFLA_INFO_KIND, kKindCan, sizeof kKindCan - 1);  // as iproute2: without the NUL
  const std::size_t data = w.nest_begin(IFLA_INFO_DATA);
  // Only the rate and the sample point: with tq, the segments and brp 0 the kernel
  // computes them (can_calc_bittiming) as for `ip link ... bitrate N`.
  can_bittiming bt{};
  bt.bitrate = r.bitrate;
  bt.sample_point = r.sample_point;
  w.attr(IFLA_CAN_BITTIMING, &bt, sizeof bt);
  if (r.fd) {
    // The kernel wants the data bit timing in the same message as FD on (can_validate).
    can_bittiming dbt{};
    dbt.bitrate = r.data_bitrate;
    dbt.sample_point = r.data_sample_point;
    w.attr(IFLA_CAN_DATA_BITTIMING, &dbt, sizeof dbt);
  }
  can_ctrlmode cm{};
  cm.mask = CAN_CTRLMODE_FD;  // change FD only; the other modes stay as they are
  cm.flags = r.fd ? CAN_CTRLMODE_FD : 0;
  w.attr(IFLA_CAN_CTRLMODE, &cm, sizeof cm);
  w.nest_end(data);
  w.nest_end(info);
  return finish(w);
}

std::size_t encode_set_up(std::span<std::uint8_t> buf, std::uint32_t seq, const char* ifname,
                          bool up) {
  if (!name_ok(ifname)) return 0;
  Writer w = begin_link(buf, RTM_NEWLINK, NLM_F_REQUEST | NLM_F_ACK, seq, ifname, up ? kIffUp : 0u,
                        kIffUp);
  return finish(w);
}

std::size_t encode_get_link(std::span<std::uint8_t> buf, std::uint32_t seq, const char* ifname) {
  if (!name_ok(ifname)) return 0;
  Writer w = begin_link(buf, RTM_GETLINK, NLM_F_REQUEST, seq, ifname, 0, 0);
  return finish(w);
}

Reply parse_ack(std::span<const std::uint8_t> bytes, std::uint32_t seq) {
  return parse(bytes, seq, nullptr);
}

Reply parse_link(std::span<const std::uint8_t> bytes, std::uint32_t seq, LinkInfo& out) {
  return parse(bytes, seq, &out);
}

RtNetlink::~RtNetlink() { close(); }

int RtNetlink::open() {
  close();
  fd_ = ::socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (fd_ < 0) return errno;
  sockaddr_nl local{};
  local.nl_family = AF_NETLINK;  // nl_pid 0: the kernel assigns the port
  // A kernel that does not answer within 2 s is treated as an error, not waited on.
  timeval tv{};
  tv.tv_sec = 2;
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0 ||
      ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) != 0) {
    const int e = errno;
    close();
    return e;
  }
  return 0;
}

void RtNetlink::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

int RtNetlink::transact(std::size_t n, std::uint32_t seq, bool link_reply, LinkInfo* out) {
  if (fd_ < 0) return EBADF;
  if (n == 0) return EINVAL;
  sockaddr_nl kernel{};
  kernel.nl_family = AF_NETLINK;
  if (::sendto(fd_, tx_.data(), n, 0, reinterpret_cast<const sockaddr*>(&kernel), sizeof kernel) <
      0)
    return errno;
  for (;;) {
    const ssize_t got = ::recv(fd_, rx_.data(), rx_.size(), MSG_TRUNC);
    if (got < 0) return errno == EAGAIN || errno == EWOULDBLOCK ? ETIMEDOUT : errno;
    if (static_cast<std::size_t>(got) > rx_.size()) return EMSGSIZE;
    const std::span<const std::uint8_t> bytes(rx_.data(), static_cast<std::size_t>(got));
    const Reply r = link_reply ? parse_link(bytes, seq, *out) : parse_ack(bytes, seq);
    switch (r.status) {
      case ReplyStatus::kOk:
        return 0;
      case ReplyStatus::kKernelError:
        return r.error;
      case ReplyStatus::kMalformed:
        return EBADMSG;
      case ReplyStatus::kNoReply:
        break;  // a datagram for an earlier request: read on
    }
  }
}

int RtNetlink::get_link(const char* ifname, LinkInfo& out) {
  const std::uint32_t seq = seq_++;
  return transact(encode_get_link(tx_, seq, ifname), seq, true, &out);
}

int RtNetlink::set_up(const char* ifname, bool up) {
  const std::uint32_t seq = seq_++;
  return transact(encode_set_up(tx_, seq, ifname, up), seq, false, nullptr);
}

int RtNetlink::set_bittiming(const char* ifname, const BitTimingRequest& r) {
  if (const int e = set_up(ifname, false); e != 0) return e;
  const std::uint32_t seq = seq_++;
  if (const int e = transact(encode_set_bittiming(tx_, seq, ifname, r), seq, false, nullptr);
      e != 0)
    return e;
  return set_up(ifname, true);
}

}  // namespace lwrctl::hal::can::netlink
