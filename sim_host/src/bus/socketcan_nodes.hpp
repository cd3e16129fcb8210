#pragma once
// The arm's CANopen nodes (7 emulated CiA 402 drives + the force sensor) on SocketCAN
// interfaces, with a candump log of what they received and sent. Shared by the plant's
// transport (lwrctl-sim plant) and the tests.
#include <array>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "bus/arm_bus.hpp"
#include "lwrctl/board/program.hpp"
#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/can/socketcan_port.hpp"

namespace lwrctl::sim {

// "vcan0" or "vcan0,vcan2" -> the names; std::invalid_argument for an empty list or
// more than hal::kMaxBuses (the board library's, lwrctl/board/program.hpp).
using board::parse_can_list;

// A SocketCAN port that records every frame it sends and receives in candump -l lines
// (time: CLOCK_REALTIME at the call, as candump -l stamps). Host code: the log grows on
// the heap.
class LoggedSocketCan final : public hal::can::Port {
 public:
  explicit LoggedSocketCan(std::string iface) : iface_(std::move(iface)) {}
  // Opens the interface with CAN FD frames; std::runtime_error naming the reason.
  void open();
  [[nodiscard]] hal::Status send(const hal::can::Frame& f) noexcept override;
  [[nodiscard]] std::size_t poll(std::span<hal::can::Frame> out) noexcept override;
  [[nodiscard]] hal::Status set_filters(std::span<const hal::can::Filter> f) noexcept override {
    return port_.set_filters(f);
  }
  [[nodiscard]] hal::can::Counters counters() const noexcept override { return port_.counters(); }
  [[nodiscard]] hal::can::BusState bus_state() const noexcept override { return port_.bus_state(); }
  [[nodiscard]] int native_handle() const noexcept { return port_.native_handle(); }
  [[nodiscard]] const std::string& log() const { return log_; }
  [[nodiscard]] const std::string& iface() const { return iface_; }
  void keep_log(bool on) { keep_ = on; }

 private:
  void record(const hal::can::Frame& f) noexcept;
  std::string iface_;
  hal::can::SocketCanPort port_;
  std::string log_;
  bool keep_ = true;
};

// Waits until one of the ports is readable or the timeout passes; true when readable.
bool wait_readable(const std::vector<std::unique_ptr<LoggedSocketCan>>& ports,
                   std::chrono::nanoseconds timeout);

}  // namespace lwrctl::sim
