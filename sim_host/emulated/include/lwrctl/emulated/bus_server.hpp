#pragma once
// The plant side of a two-process run (`lwrctl-sim plant`): the nodes of one or two buses
// served by one loop. On each bus the received frames are queued and handled in order,
// but only up to a SYNC number (a plant that fell behind takes one SYNC per physics
// step; the frames after it wait), and after every wait every node is ticked, whether
// or not a frame arrived: the nodes' time-driven parts (heartbeat producer, CiA 402
// automatic transitions) run on time, not on traffic (CiA 301 §7.2.8.3.2.2: a producer
// sends every 0x1017 ms on a quiet bus too). Waiting and time are the program's
// (BusServer::Clock): only programs own clocks. Host library: heap at set-up only
// (the queues grow to the frames one cycle brings, then stay).
#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <vector>

#include "lwrctl/emulated/node.hpp"

namespace lwrctl::emulated {

class BusServer {
 public:
  // The program's side of the loop.
  struct Clock {
    virtual ~Clock() = default;
    // Blocks until a frame may be pending on one of the ports, or `timeout_ns` passed;
    // true when one may be (a poll(2)-style readiness).
    virtual bool wait(std::uint64_t timeout_ns) = 0;
    [[nodiscard]] virtual std::uint64_t now_ns() = 0;
  };

  // Bus b is the b-th port added.
  void add_bus(can::Port& port) { buses_.push_back(Bus{&port, {}, {}, 0}); }
  void add(std::size_t bus, Node& n) { buses_.at(bus).nodes.push_back(&n); }

  // One turn of the loop: waits up to `wait_ns` for frames (not when frames below the
  // limit are queued already), receives what is pending on every port, lets the nodes
  // handle the queued frames up to `sync_limit` SYNCs per bus, then ticks every node.
  // Returns true when a frame was received.
  bool step(Clock& clock, long sync_limit, std::uint64_t wait_ns);

  [[nodiscard]] long syncs(std::size_t bus) const noexcept { return buses_[bus].syncs; }
  [[nodiscard]] long min_syncs() const noexcept;
  [[nodiscard]] bool queued(long sync_limit) const noexcept;  // frames that may be handled now
  [[nodiscard]] std::size_t buses() const noexcept { return buses_.size(); }

 private:
  struct Bus {
    can::Port* port;
    std::vector<Node*> nodes;
    std::deque<can::Frame> queue;  // received, not yet handled
    long syncs;                    // SYNCs handled
  };
  std::vector<Bus> buses_;
  std::array<can::Frame, 32> rx_{};
};

}  // namespace lwrctl::emulated
