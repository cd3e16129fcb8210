#include "lwrctl/hal/can/socketcan_port.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/errqueue.h>
#include <linux/net_tstamp.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <ctime>

namespace lwrctl::hal::can {

namespace {

// Messages per recvmmsg() call: enough to drain a 1 kHz cycle's PDOs of 7 drives in one
// or two system calls, small enough for the stack (16 x (72 + 80) bytes).
constexpr std::size_t kBatch = 16;
// One SO_RXQ_OVFL counter and one scm_timestamping per message.
constexpr std::size_t kControlBytes =
    CMSG_SPACE(sizeof(std::uint32_t)) + CMSG_SPACE(sizeof(struct scm_timestamping));

// Error classes the port listens to. Left out: CAN_ERR_LOSTARB, CAN_ERR_PROT, CAN_ERR_TRX
// and CAN_ERR_BUSERROR, which a driver with bus-error reporting sends per faulty frame
// (a flood on a disturbed bus that would crowd the data frames out of the receive
// buffer); the state changes they lead to arrive as CAN_ERR_CRTL / CAN_ERR_BUSOFF.
constexpr can_err_mask_t kErrorMask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_ACK |
                                      CAN_ERR_BUSOFF | CAN_ERR_RESTARTED | CAN_ERR_CNT;

static_assert(sizeof(can_frame) == CAN_MTU && sizeof(canfd_frame) == CANFD_MTU);
static_assert(CANFD_BRS == flag::kBrs && CANFD_ESI == flag::kEsi && CANFD_FDF == flag::kFd,
              "frame.hpp's FD flag values are Linux's");

struct RxSlot {
  canfd_frame frame;
  alignas(cmsghdr) std::array<unsigned char, kControlBytes> control;
};

bool set_int_option(int fd, int level, int name, int value) noexcept {
  return ::setsockopt(fd, level, name, &value, sizeof(value)) == 0;
}

std::uint64_t to_ns(const timespec& ts) noexcept {
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000u +
         static_cast<std::uint64_t>(ts.tv_nsec);
}

// Kernel frame -> hal frame. `bytes` is what recvmmsg() returned: CAN_MTU for classic
// (and error) frames, CANFD_MTU for FD frames.
Frame from_kernel(const canfd_frame& k, std::size_t bytes) noexcept {
  Frame f{};
  const bool extended = (k.can_id & CAN_EFF_FLAG) != 0;
  f.id = k.can_id & (extended ? CAN_EFF_MASK : CAN_SFF_MASK);
  if (extended) f.flags |= flag::kExtended;
  if (bytes == CANFD_MTU) {
    f.flags = static_cast<std::uint8_t>(f.flags | flag::kFd | (k.flags & (CANFD_BRS | CANFD_ESI)));
    f.len = k.len <= kMaxFdLength ? k.len : static_cast<std::uint8_t>(kMaxFdLength);
  } else {
    if ((k.can_id & CAN_RTR_FLAG) != 0) f.flags |= flag::kRtr;
    f.len = k.len <= kMaxClassicLength ? k.len : static_cast<std::uint8_t>(kMaxClassicLength);
  }
  if (!f.rtr()) std::memcpy(f.data.data(), k.data, f.len);
  return f;
}

}  // namespace

ErrorFrameEffect decode_error_frame(std::uint32_t error_class,
                                    std::span<const std::uint8_t, 8> data) noexcept {
  ErrorFrameEffect e{};
  if ((error_class & CAN_ERR_CRTL) != 0) {
    const std::uint8_t crtl = data[1];
    e.controller_rx_overflow = (crtl & CAN_ERR_CRTL_RX_OVERFLOW) != 0;
    e.controller_tx_overflow = (crtl & CAN_ERR_CRTL_TX_OVERFLOW) != 0;
    e.warning = (crtl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
    // Fault confinement has three states; the warning level (>= 96) is still error
    // active, so a warning frame after a passive one means "back to active".
    if ((crtl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0) {
      e.state_changed = true;
      e.state = BusState::kErrorPassive;
    } else if (e.warning) {
      e.state_changed = true;
      e.state = BusState::kErrorActive;
    } else if ((crtl & CAN_ERR_CRTL_ACTIVE) != 0) {
      e.state_changed = true;
      e.state = BusState::kErrorActive;
      e.warning_cleared = true;
    }
  }
  if ((error_class & CAN_ERR_CNT) != 0) {
    e.has_counters = true;
    e.tx_error_counter = data[6];
    e.rx_error_counter = data[7];
  }
  e.tx_timeout = (error_class & CAN_ERR_TX_TIMEOUT) != 0;
  e.no_ack = (error_class & CAN_ERR_ACK) != 0;
  if ((error_class & CAN_ERR_BUSOFF) != 0) {
    e.bus_off = true;
    e.state_changed = true;
    e.state = BusState::kBusOff;
  }
  // A restart is the newest event a frame can report: the controller is error active
  // again with cleared counters (can-dev's can_restart()).
  if ((error_class & CAN_ERR_RESTARTED) != 0) {
    e.restarted = true;
    e.state_changed = true;
    e.state = BusState::kErrorActive;
    e.warning_cleared = true;
  }
  return e;
}

Status send_errno_status(int errno_value) noexcept {
  switch (errno_value) {
    case ENOBUFS:  // device queue (qdisc) full: the frame was not queued
    case EAGAIN:   // socket send buffer full (EWOULDBLOCK is EAGAIN on Linux)
      return Status::kQueueFull;
    case ENETDOWN:  // interface down: no bus activity, as bus-off
      return Status::kBusOff;
    case EINVAL:    // e.g. an FD frame on a socket without CAN_RAW_FD_FRAMES
    case EMSGSIZE:  // frame larger than the interface's MTU
      return Status::kInvalidFrame;
    case EBADF:
    case ENOTCONN:
    case ENODEV:  // interface removed
    case ENXIO:
      return Status::kInvalidArgument;
    default:
      return Status::kUnsupported;
  }
}

SocketCanPort::~SocketCanPort() {
  if (fd_ >= 0) (void)close();
}

Status SocketCanPort::fail(Status s, int err) noexcept {
  last_errno_ = err;
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  fd_frames_ = false;
  return s;
}

Status SocketCanPort::open(const char* interface_name, const SocketCanOptions& options) noexcept {
  if (fd_ >= 0) return Status::kBusy;
  last_errno_ = 0;
  if (interface_name == nullptr) return fail(Status::kInvalidArgument, EINVAL);
  const std::size_t name_len = ::strnlen(interface_name, IFNAMSIZ);
  if (name_len == 0 || name_len >= IFNAMSIZ) return fail(Status::kInvalidArgument, EINVAL);

  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0) return fail(Status::kUnsupported, errno);  // EAFNOSUPPORT: no CAN in this kernel

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, interface_name, name_len);
  if (::ioctl(fd_, SIOCGIFINDEX, &ifr) != 0) return fail(Status::kInvalidArgument, errno);
  const int ifindex = ifr.ifr_ifindex;
  if (::ioctl(fd_, SIOCGIFMTU, &ifr) != 0) return fail(Status::kInvalidArgument, errno);
  const bool fd_capable = ifr.ifr_mtu >= static_cast<int>(CANFD_MTU);

  fd_frames_ = options.fd && fd_capable;
  if (fd_frames_ && !set_int_option(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, 1)) {
    return fail(Status::kUnsupported, errno);
  }
  if (options.receive_buffer_bytes > 0 &&
      !set_int_option(fd_, SOL_SOCKET, SO_RCVBUF, options.receive_buffer_bytes)) {
    return fail(Status::kUnsupported, errno);
  }
  if (options.send_buffer_bytes > 0 &&
      !set_int_option(fd_, SOL_SOCKET, SO_SNDBUF, options.send_buffer_bytes)) {
    return fail(Status::kUnsupported, errno);
  }
  if (!set_int_option(fd_, SOL_SOCKET, SO_RXQ_OVFL, 1)) return fail(Status::kUnsupported, errno);
  timestamps_ = options.timestamps;
  if (timestamps_ && !set_int_option(fd_, SOL_SOCKET, SO_TIMESTAMPING,
                                     SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE)) {
    return fail(Status::kUnsupported, errno);
  }
  const can_err_mask_t err_mask = options.error_frames ? kErrorMask : 0u;
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
    return fail(Status::kUnsupported, errno);
  }

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  // ENODEV: the interface is not a CAN interface.
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0) {
    return fail(Status::kInvalidArgument, errno);
  }
  counters_ = Counters{};
  errors_ = SocketCanErrorStats{};
  state_ = BusState::kErrorActive;
  socket_drops_ = 0;
  // The filters set before open() apply from here on (a closed port keeps them).
  const Status s = set_filters(std::span<const Filter>(filters_.data(), filter_count_));
  if (s != Status::kOk) return fail(s, last_errno_);
  return Status::kOk;
}

Status SocketCanPort::close() noexcept {
  if (fd_ < 0) return Status::kInvalidArgument;
  ::close(fd_);
  fd_ = -1;
  fd_frames_ = false;
  return Status::kOk;
}

Status SocketCanPort::set_filters(std::span<const Filter> filters) noexcept {
  if (filters.size() > kMaxFilters) return Status::kNoSpace;
  if (fd_ >= 0) {
    // No filters means "accept everything" here; to the kernel an empty CAN_RAW_FILTER
    // means "receive nothing", so that is one filter with a zero mask.
    std::array<can_filter, kMaxFilters> k{};
    std::size_t n = filters.size();
    if (n == 0) {
      k[0] = can_filter{0u, 0u};
      n = 1;
    }
    for (std::size_t i = 0; i < filters.size(); ++i) {
      const Filter& f = filters[i];
      // CAN_EFF_FLAG in the mask: the IDE flag must match, as in filter_matches().
      k[i].can_id = f.id | (f.extended ? CAN_EFF_FLAG : 0u);
      k[i].can_mask = f.mask | CAN_EFF_FLAG;
    }
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, k.data(),
                     static_cast<socklen_t>(n * sizeof(can_filter))) != 0) {
      last_errno_ = errno;
      return Status::kUnsupported;
    }
  }
  if (filters.data() != filters_.data()) {
    for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
  }
  filter_count_ = filters.size();
  return Status::kOk;
}

Status SocketCanPort::send(const Frame& frame) noexcept {
  Status s = Status::kOk;
  if (fd_ < 0) {
    s = Status::kInvalidArgument;
  } else if (state_ == BusState::kBusOff) {
    s = Status::kBusOff;
  } else if (validate(frame) != Status::kOk) {
    s = Status::kInvalidFrame;
  } else if (frame.fd() && !fd_frames_) {
    s = Status::kUnsupported;  // classic-only interface or port: the frame cannot go on this bus
  }
  if (s != Status::kOk) {
    ++counters_.tx_dropped;
    return s;
  }

  canfd_frame k{};
  k.can_id = frame.id | (frame.extended() ? CAN_EFF_FLAG : 0u) | (frame.rtr() ? CAN_RTR_FLAG : 0u);
  k.len = frame.len;
  std::size_t size = CAN_MTU;
  if (frame.fd()) {
    k.flags = static_cast<__u8>(CANFD_FDF | (frame.flags & (flag::kBrs | flag::kEsi)));
    size = CANFD_MTU;
  }
  if (!frame.rtr()) std::memcpy(k.data, frame.data.data(), frame.len);

  const ssize_t n = ::send(fd_, &k, size, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(size)) {
    ++counters_.tx_frames;
    return Status::kOk;
  }
  last_errno_ = n < 0 ? errno : EMSGSIZE;  // a short write would be a truncated frame
  s = send_errno_status(last_errno_);
  if (s == Status::kQueueFull) ++errors_.queue_full;
  ++counters_.tx_dropped;
  return s;
}

void SocketCanPort::apply_error_frame(std::uint32_t error_class,
                                      std::span<const std::uint8_t, 8> data) noexcept {
  const ErrorFrameEffect e = decode_error_frame(error_class, data);
  ++errors_.error_frames;
  if (e.state_changed) state_ = e.state;
  if (e.warning) errors_.warning = true;
  if (e.warning_cleared) errors_.warning = false;
  if (e.has_counters) {
    errors_.tx_error_counter = e.tx_error_counter;
    errors_.rx_error_counter = e.rx_error_counter;
  }
  if (e.restarted) {
    ++errors_.restarts;
    errors_.tx_error_counter = 0;
    errors_.rx_error_counter = 0;
  }
  if (e.bus_off) ++errors_.bus_off;
  if (e.controller_rx_overflow) {
    ++errors_.controller_rx_overflow;
    ++counters_.rx_overflow;  // at least one frame lost before it reached the socket
  }
  if (e.controller_tx_overflow) ++errors_.controller_tx_overflow;
  if (e.tx_timeout) ++errors_.tx_timeouts;
  if (e.no_ack) ++errors_.no_ack;
}

std::size_t SocketCanPort::poll(std::span<Frame> out) noexcept {
  if (fd_ < 0) return 0;
  std::array<RxSlot, kBatch> slots;  // filled by the kernel; no need to zero them
  std::array<iovec, kBatch> iov{};
  std::array<mmsghdr, kBatch> msgs{};
  std::size_t stored = 0;
  while (stored < out.size()) {
    // Never receive more than fits: error frames take slots too, so a batch may store
    // fewer frames than it received, never more.
    const std::size_t want = out.size() - stored < kBatch ? out.size() - stored : kBatch;
    for (std::size_t i = 0; i < want; ++i) {
      iov[i] = iovec{&slots[i].frame, sizeof(canfd_frame)};
      msgs[i] = mmsghdr{};
      msgs[i].msg_hdr.msg_iov = &iov[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
      msgs[i].msg_hdr.msg_control = slots[i].control.data();
      msgs[i].msg_hdr.msg_controllen = slots[i].control.size();
    }
    const int got =
        ::recvmmsg(fd_, msgs.data(), static_cast<unsigned>(want), MSG_DONTWAIT, nullptr);
    if (got <= 0) {
      if (got < 0 && errno != EAGAIN) last_errno_ = errno;
      break;
    }
    for (std::size_t i = 0; i < static_cast<std::size_t>(got); ++i) {
      msghdr& h = msgs[i].msg_hdr;
      std::uint64_t stamp = 0;
      for (cmsghdr* c = CMSG_FIRSTHDR(&h); c != nullptr; c = CMSG_NXTHDR(&h, c)) {
        if (c->cmsg_level != SOL_SOCKET) continue;
        if (c->cmsg_type == SO_RXQ_OVFL) {
          std::uint32_t drops = 0;
          std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
          // Cumulative per socket; the difference is what was lost since the last frame.
          counters_.rx_overflow += drops - socket_drops_;
          socket_drops_ = drops;
        } else if (c->cmsg_type == SCM_TIMESTAMPING) {
          scm_timestamping ts{};
          std::memcpy(&ts, CMSG_DATA(c), sizeof(ts));
          stamp = to_ns(ts.ts[0]);  // ts[0]: software stamp; ts[2] would be the controller's
        }
      }
      const std::size_t bytes = msgs[i].msg_len;
      const canfd_frame& k = slots[i].frame;
      if (bytes != CAN_MTU && bytes != CANFD_MTU) continue;  // not a CAN / CAN FD frame (CAN XL)
      if ((k.can_id & CAN_ERR_FLAG) != 0) {
        std::array<std::uint8_t, 8> data{};
        std::memcpy(data.data(), k.data, data.size());
        apply_error_frame(k.can_id & CAN_ERR_MASK, data);
        continue;
      }
      Frame& f = out[stored++];
      f = from_kernel(k, bytes);
      f.timestamp_ns = timestamps_ ? stamp : 0;
      ++counters_.rx_frames;
    }
    if (static_cast<std::size_t>(got) < want) break;  // the socket had no more
  }
  return stored;
}

bool SocketCanPort::wait(std::chrono::nanoseconds timeout) noexcept {
  if (fd_ < 0) return false;
  const std::int64_t ns = timeout.count() > 0 ? static_cast<std::int64_t>(timeout.count()) : 0;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  pollfd p{fd_, POLLIN, 0};
  for (;;) {
    const int r = ::ppoll(&p, 1, &ts, nullptr);
    if (r > 0) {
      if ((p.revents & POLLIN) != 0) return true;
      // A pending socket error (ENETDOWN when the interface went down, ENODEV when it
      // went away) makes ppoll() return at once: reading SO_ERROR clears it, so the
      // next wait() waits again instead of spinning.
      int err = 0;
      socklen_t len = sizeof(err);
      if (::getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len) == 0 && err != 0) last_errno_ = err;
      return false;
    }
    if (r == 0) return false;
    if (errno != EINTR) {
      last_errno_ = errno;
      return false;
    }
    // EINTR: glibc's ppoll() leaves ts as it was, so an interrupted wait restarts with
    // the full timeout; poll_wait() bounds its total by a deadline.
  }
}

std::size_t SocketCanPort::poll_wait(std::span<Frame> out,
                                     std::chrono::nanoseconds timeout) noexcept {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const std::size_t n = poll(out);
    if (n > 0 || out.empty() || fd_ < 0) return n;
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds::zero()) return 0;
    if (!wait(std::chrono::duration_cast<std::chrono::nanoseconds>(left))) return 0;
  }
}

}  // namespace lwrctl::hal::can
