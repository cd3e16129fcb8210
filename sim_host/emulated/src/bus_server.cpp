#include "lwrctl/emulated/bus_server.hpp"

#include <algorithm>

#include "lwrctl/hal/cia301/cob_id.hpp"

namespace lwrctl::emulated {

long BusServer::min_syncs() const noexcept {
  long m = buses_.empty() ? 0 : buses_[0].syncs;
  for (const Bus& b : buses_) m = std::min(m, b.syncs);
  return m;
}

bool BusServer::queued(long sync_limit) const noexcept {
  return std::any_of(buses_.begin(), buses_.end(),
                     [&](const Bus& b) { return !b.queue.empty() && b.syncs < sync_limit; });
}

bool BusServer::step(Clock& clock, long sync_limit, std::uint64_t wait_ns) {
  // Whether or not the wait saw a frame, the nodes are served and ticked: a quiet bus
  // must not stop their clocks (the heartbeats were sent only when a frame arrived).
  if (!queued(sync_limit)) (void)clock.wait(wait_ns);
  bool received = false;
  for (Bus& b : buses_) {
    for (;;) {
      const std::size_t n = b.port->poll(rx_);
      for (std::size_t i = 0; i < n; ++i) b.queue.push_back(rx_[i]);
      received = received || n > 0;
      if (n < rx_.size()) break;
    }
    const std::uint64_t now = clock.now_ns();
    while (!b.queue.empty() && b.syncs < sync_limit) {
      const can::Frame f = b.queue.front();
      b.queue.pop_front();
      for (Node* node : b.nodes) node->on_frame(f, now);
      if (f.id == hal::cia301::cob::kSync) ++b.syncs;
    }
    for (Node* node : b.nodes) node->tick(clock.now_ns());
  }
  return received;
}

}  // namespace lwrctl::emulated
