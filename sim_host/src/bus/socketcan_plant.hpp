#pragma once
// `lwrctl-sim plant`: the plant side of the two-process loop (issue 10). The Transport
// of the runner whose controller is another process: the emulated drives and the force
// sensor answer on SocketCAN interfaces, and each cycle waits for the controller's SYNC
// on every bus, so the Bullet plant advances one step per SYNC (paced by the controller,
// as real drives are). At a SYNC the nodes sample the plant's state (TPDOs) and apply the
// torque of the RPDO received before it, exactly as in the in-process canopen transport
// (docs/vcan.md "Timing").
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "bus/arm_bus.hpp"
#include "lwrctl/sim/transport.hpp"

namespace lwrctl::sim {

struct SocketCanPlantOptions {
  std::vector<std::string> ifaces{"vcan0", "vcan2"};  // one per bus of `net`
  // The network as the bus file gives it (board::load_bus_file: the controller reads the
  // same file): node-ID and bus of each drive and of the sensor, classic or FD. The
  // emulated nodes answer on these node-IDs, on these buses.
  hal::JointDrivesConfig net{};
  ArmDrives arm{};  // per drive: encoder counts, gear ratio, rated torque
  // Per node (joints 0..6, then the sensor at hal::kSensorSlot): the CiA 306 EDS file the
  // emulated node builds its dictionary from (the bus file's `eds`); empty: the committed one.
  std::array<std::string, hal::kJointCount + 1> eds{};
  double dt = 0.001;
  double start_timeout_s = 20.0;  // power-on to every drive in operation enabled (StartTimeout)
  double sync_timeout_s = 1.0;    // no SYNC for this long: the controller is gone
  double finish_timeout_s = 2.0;  // after the run: silence that ends the service
  int rt_priority = 0;            // SCHED_FIFO priority from start() on (0: unchanged)
};

class SocketCanPlantTransport final : public Transport {
 public:
  explicit SocketCanPlantTransport(const SocketCanPlantOptions& opt);
  ~SocketCanPlantTransport() override;
  [[nodiscard]] std::string_view name() const override { return "socketcan-plant"; }
  // Opens the interfaces, powers the nodes on and serves the bus until the controller has
  // configured and enabled every drive (std::runtime_error on a timeout or an interface
  // that does not open).
  [[nodiscard]] firmware::Status start(const Measurement& first) override;
  [[nodiscard]] const ControllerReply& cycle(const Measurement& m, double dt) override;
  // Keeps the nodes answering (plant frozen) until the controller stopped them by NMT
  // or the bus went silent: the controller's deactivate needs the drives.
  void finish() override;
  void write_outputs(const std::filesystem::path& dir) const override;  // bus.log
  // "N SYNC-paced steps, wall time between SYNCs: median, p99, max".
  [[nodiscard]] std::string sync_report() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  ControllerReply reply_{};
};

}  // namespace lwrctl::sim
