#pragma once
// The seam between the simulated arm and the controller. One cycle: the measurement
// goes to the controller, its reply (the torque to hold until the next cycle) comes
// back. DirectTransport calls Controller::step in-process; a CANopen or SocketCAN
// transport implements the same interface over the bus (PDOs / frames), and the closed
// loop (closed_loop.hpp), the ground truth, the statistics and the output stay as they are.
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <utility>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {

// What the host gets back from one controller cycle: the part of firmware::Output
// the runner records (what a bus transport has to carry back).
struct ControllerReply {
  Vec7 tau = Vec7::Zero();               // torque to apply until the next cycle [N m]
  Vec7 residual = Vec7::Zero();          // observer residual r_k (eq. 21)
  Vec7 tau_ext_estimate = Vec7::Zero();  // -r_k
  double fallback_blend = 0.0;           // 0 = eq. 19 tasks, 1 = joint impedance
  firmware::Mode mode = firmware::Mode::kNotStarted;
  firmware::StatusFlags status{};
  firmware::CollisionReport collision{};  // the collision pipeline's report (issue 12)
  // Non-empty: the transport failed (e.g. a drive fault on the bus); the run stops
  // there with result.status = "bus_fault". tau is still what reached the plant.
  std::string bus_fault;
};

class Transport {
 public:
  virtual ~Transport() = default;
  [[nodiscard]] virtual std::string_view name() const = 0;
  // Arms the (configured) controller at the first measurement: Controller::start.
  [[nodiscard]] virtual firmware::Status start(const Measurement& first) = 0;
  // One control cycle; dt is the time since the previous cycle (or start). The
  // reference stays valid until the next call.
  [[nodiscard]] virtual const ControllerReply& cycle(const Measurement& m, double dt) = 0;
  // The transport's own outputs into the run's folder (canopen: bus.log).
  virtual void write_outputs(const std::filesystem::path& /*dir*/) const {}
  // After the last cycle (or a stop): e.g. the SocketCAN plant keeps its nodes answering
  // until the controller has taken the drives down.
  virtual void finish() {}
};

// The controller in the same process: cycle() is Controller<Stack>::step.
template <class Stack>
class DirectTransport final : public Transport {
 public:
  // ctrl: configured (Controller::configure returned kOk), not started.
  explicit DirectTransport(std::unique_ptr<firmware::Controller<Stack>> ctrl)
      : ctrl_(std::move(ctrl)) {}
  [[nodiscard]] std::string_view name() const override { return "direct"; }
  [[nodiscard]] firmware::Status start(const Measurement& m) override {
    return ctrl_->start(m.q, m.qd, m.tip_force);
  }
  [[nodiscard]] const ControllerReply& cycle(const Measurement& m, double dt) override {
    firmware::Input in{m.q, m.qd, m.tip_force, dt};
    in.joints_fresh = m.joints_fresh;  // all fresh from the plant; a bus measurement may clear bits
    in.force_fresh = m.force_fresh;
    const firmware::Output<Stack>& out = ctrl_->step(in);
    reply_.tau = out.tau;
    reply_.residual = out.residual;
    reply_.tau_ext_estimate = out.tau_ext_estimate;
    reply_.fallback_blend = out.fallback_blend;
    reply_.mode = out.mode;
    reply_.status = out.status;
    reply_.collision = out.collision;
    return reply_;
  }
  [[nodiscard]] const firmware::Controller<Stack>& controller() const { return *ctrl_; }

 private:
  std::unique_ptr<firmware::Controller<Stack>> ctrl_;
  ControllerReply reply_{};
};

}  // namespace lwrctl::sim
