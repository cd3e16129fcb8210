#include "bus/socketcan_nodes.hpp"

#include <poll.h>

#include <ctime>
#include <sstream>
#include <stdexcept>

#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/sim/canopen_transport.hpp"
#include "lwrctl/sim/runner.hpp"

namespace lwrctl::sim {

void LoggedSocketCan::open() {
  hal::can::SocketCanOptions o{};
  o.fd = true;
  o.error_frames = true;
  const hal::Status s = port_.open(iface_.c_str(), o);
  if (s != hal::Status::kOk)
    throw BusError("cannot open CAN interface '" + iface_ + "': " + hal::to_string(s) + " (errno " +
                   std::to_string(port_.last_errno()) + ")");
}

void LoggedSocketCan::record(const hal::can::Frame& f) noexcept {
  if (!keep_) return;
  hal::can::Frame g = f;
  if (g.timestamp_ns == 0) {
    timespec ts{};
    clock_gettime(CLOCK_REALTIME, &ts);
    g.timestamp_ns = static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull +
                     static_cast<std::uint64_t>(ts.tv_nsec);
  }
  std::array<char, hal::can::kCandumpLineMax> line{};
  std::size_t n = 0;
  if (hal::can::format_candump(g, iface_, line, n) != hal::Status::kOk) return;
  if (log_.size() + n > kMaxBusLogBytes) {
    keep_ = false;  // the bound of bus.log (canopen_transport.hpp)
    return;
  }
  try {
    log_.append(line.data(), n);
  } catch (...) {
    keep_ = false;  // out of memory: stop logging rather than lose the loop
  }
}

hal::Status LoggedSocketCan::send(const hal::can::Frame& f) noexcept {
  const hal::Status s = port_.send(f);
  if (s == hal::Status::kOk) record(f);
  return s;
}

std::size_t LoggedSocketCan::poll(std::span<hal::can::Frame> out) noexcept {
  const std::size_t n = port_.poll(out);
  for (std::size_t i = 0; i < n; ++i) record(out[i]);
  return n;
}

bool wait_readable(const std::vector<std::unique_ptr<LoggedSocketCan>>& ports,
                   std::chrono::nanoseconds timeout) {
  std::array<pollfd, hal::kMaxBuses> fds{};
  for (std::size_t i = 0; i < ports.size(); ++i)
    fds[i] = pollfd{ports[i]->native_handle(), POLLIN, 0};
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(timeout.count() / 1'000'000'000);
  ts.tv_nsec = static_cast<long>(timeout.count() % 1'000'000'000);
  return ppoll(fds.data(), ports.size(), &ts, nullptr) > 0;
}

}  // namespace lwrctl::sim
