#pragma once
// The controller behind the CANopen bus (issue 9 section 4): the firmware Controller<Stack>
// reads and writes through the hal's JointDrives facade on one port of each of two
// InprocBuses (CanopenOptions::buses); the strict emulated CiA 402 drives (nodes 1-7)
// and the force/torque sensor node (node 8) sit on another port of their bus and sample / drive the
// Bullet plant through the JointPlantIo / TipForceSource seam
// (sim_host/emulated/include/lwrctl/emulated/plant_io.hpp).
//
// Lock-step, one call of cycle(m, dt) per control cycle k (docs/hal.md, "The canopen
// transport"):
//   1. the SYNC sent at the end of cycle k-1 is delivered: every drive samples the
//      plant's measurement m_k (q, qd; the sensor the tip force) and sends its TPDOs,
//      and applies the torque of the RPDO received before that SYNC (tau_{k-1},
//      quantized to 0.1 mN m, or to per mille of its rated torque with
//      CanopenOptions::torque_object = kTargetTorquePerMille) until the next SYNC;
//   2. the facade's read() decodes the TPDOs (encoder / velocity / force quantization);
//   3. Controller::step(q, qd, tip force, dt) -> tau_k;
//   4. the facade's write(tau_k): RPDOs and the next SYNC, applied in cycle k+1.
// The reply's tau is what the drives apply in step 1 (the closed loop applies it to
// the plant), so the plant sees the controller's torque one cycle late and quantized.
// start() runs the lifecycle: init, configure (SDO), activate, with the drives
// sampling the first measurement (the plant is not stepped), then Controller::start
// on what the bus delivered.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/hal/joint_drives.hpp"
#include "lwrctl/sim/plant.hpp"
#include "lwrctl/sim/transport.hpp"

namespace lwrctl::sim {

// The bound of bus.log (as the CSV's default, RunLimits::max_csv_bytes).
inline constexpr std::size_t kMaxBusLogBytes = std::size_t{256} << 20;

struct CanopenOptions {
  double dt = 0.001;  // SYNC period [s]
  Vec7 rated_torque =
      Vec7::Constant(176.0);  // 0x6076 of each drive [N m] (per mille unit; 0x6072 limit)
  // The target / actual torque objects the facade maps. 0.1 mN m (0x2071 / 0x2077) by
  // default: per mille of the torque limit (0x6071) leaves the tool tip a 0.3 mm offset
  // during constant pushes (docs/results.md, "Through the CANopen bus").
  hal::TorqueObject torque_object = hal::TorqueObject::kTargetTorqueFine;
  // The buses (docs/hal.md "Bus budget"): by default two CAN FD buses, joints 1-4 on
  // the first, joints 5-7 and the sensor on the second (the layout that fits 1 ms under
  // 70 %); buses = 1 puts every node on one bus. pdo_format: FD with bit rate switch, or
  // classic frames.
  int buses = 2;
  hal::cia301::PdoFormat pdo_format = hal::cia301::PdoFormat::kFdBrs;
  std::string iface = "can0";   // interface name of the first bus in bus.log
  std::string iface2 = "can1";  // and of the second
  // Fault injection for the tests: from this time on (s after start), the drive of
  // joint `fault_joint` (0..6) reports an over-temperature fault (EMCY 0x4310).
  std::optional<double> fault_at;
  int fault_joint = 3;
  // From this time on, for feedback_loss_cycles cycles, every TPDO1 of joint
  // feedback_loss_joint (0..6) is dropped on the bus (docs/hal.md, "Faults").
  std::optional<double> feedback_loss_at;
  int feedback_loss_cycles = 0;
  int feedback_loss_joint = 3;
  // The bound of the candump log (bus.log); the frames beyond it are counted (log_lost()).
  std::size_t max_log_bytes = kMaxBusLogBytes;
};

// The bus, the facade, the emulated nodes and the candump log (no controller).
class CanopenBus {
 public:
  explicit CanopenBus(const CanopenOptions& opt);
  ~CanopenBus();
  CanopenBus(const CanopenBus&) = delete;
  CanopenBus& operator=(const CanopenBus&) = delete;

  // init, configure, activate while the nodes sample m; false with error() on failure.
  bool bring_up(const Measurement& m);
  // Steps 1-2 above: the nodes sample m and apply the torque received before this SYNC
  // (`applied`), the facade reads; `seen` is what the controller gets. false once the
  // facade is in error (error() says why).
  bool sample(const Measurement& m, Measurement& seen, Vec7& applied);
  // Step 4: RPDOs with tau and the next SYNC.
  bool write(const Vec7& tau);
  // The reaction to the controller's latched fault: quick stop, then disable
  // (JointDrives::deactivate); the run ends as a bus fault naming `why`.
  void quick_stop(const std::string& why);
  // Empty while the bus is fine.
  [[nodiscard]] const std::string& error() const;
  // candump -l lines of every delivered frame, up to kMaxBusLogBytes (a 1000 s run's
  // log would be about 1 GB); the frames after that are counted, not logged.
  [[nodiscard]] const std::string& log() const;
  [[nodiscard]] std::size_t log_lost() const;
  [[nodiscard]] long cycles() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

template <class Stack>
class CanopenTransport final : public Transport {
 public:
  // ctrl: configured (Controller::configure returned kOk), not started.
  CanopenTransport(std::unique_ptr<firmware::Controller<Stack>> ctrl, const CanopenOptions& opt)
      : ctrl_(std::move(ctrl)), bus_(opt) {}
  [[nodiscard]] std::string_view name() const override { return "canopen"; }
  [[nodiscard]] firmware::Status start(const Measurement& first) override {
    // A bus that does not come up is not the scenario's fault: std::runtime_error.
    if (!bus_.bring_up(first)) throw std::runtime_error(bus_.error());
    Measurement seen;
    // The first SYNC after activation: what the bus delivers of `first`.
    if (!bus_.sample(first, seen, pending_applied_)) throw std::runtime_error(bus_.error());
    pending_ = seen;
    have_pending_ = true;
    return ctrl_->start(seen.q, seen.qd, seen.tip_force);
  }
  [[nodiscard]] const ControllerReply& cycle(const Measurement& m, double dt) override {
    Measurement seen;
    Vec7 applied = Vec7::Zero();
    bool ok = true;
    if (have_pending_) {  // cycle 0: the sample start() took (the same plant state)
      seen = pending_;
      applied = pending_applied_;
      have_pending_ = false;
    } else {
      ok = bus_.sample(m, seen, applied);
    }
    reply_.tau = applied;
    if (!ok) {
      reply_.bus_fault = bus_.error();
      return reply_;
    }
    firmware::Input in{seen.q, seen.qd, seen.tip_force, dt};
    in.joints_fresh = seen.joints_fresh;  // a missing feedback PDO is stale data, not NaN
    in.force_fresh = seen.force_fresh;
    const firmware::Output<Stack>& out = ctrl_->step(in);
    reply_.residual = out.residual;
    reply_.tau_ext_estimate = out.tau_ext_estimate;
    reply_.fallback_blend = out.fallback_blend;
    reply_.mode = out.mode;
    reply_.status = out.status;
    if (!bus_.write(out.tau)) reply_.bus_fault = bus_.error();
    if (out.mode == firmware::Mode::kFault && reply_.bus_fault.empty()) {
      bus_.quick_stop("the controller latched a fault (stale joint data for more than " +
                      std::to_string(ctrl_->config().safety.stale_fault_cycles) +
                      " cycles): drives quick-stopped");
      reply_.bus_fault = bus_.error();
    }
    return reply_;
  }
  void write_outputs(const std::filesystem::path& dir) const override;
  [[nodiscard]] const CanopenBus& bus() const { return bus_; }
  [[nodiscard]] const firmware::Controller<Stack>& controller() const { return *ctrl_; }

 private:
  std::unique_ptr<firmware::Controller<Stack>> ctrl_;
  CanopenBus bus_;
  ControllerReply reply_{};
  Measurement pending_{};
  Vec7 pending_applied_ = Vec7::Zero();
  bool have_pending_ = false;
};

// bus.log in dir (candump -l format); throws OutputError if it cannot be written.
void write_bus_log(const CanopenBus& bus, const std::filesystem::path& dir);

template <class Stack>
void CanopenTransport<Stack>::write_outputs(const std::filesystem::path& dir) const {
  write_bus_log(bus_, dir);
}

}  // namespace lwrctl::sim
