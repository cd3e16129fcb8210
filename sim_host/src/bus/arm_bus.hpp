#pragma once
// The arm's CANopen network on the simulation's side: the emulated nodes built from the
// drive data of the board library (lwrctl/board/arm_bus.hpp: drive data, bus layout,
// facade configuration, error messages, end of run; the board program lwrctl-board and
// lwrctl-ctrl use the same), and the plant's measurement as the nodes see it. The
// in-process canopen transport and `lwrctl-sim plant` take the nodes from here.
#include <array>
#include <cstdint>
#include <string>

#include "lwrctl/board/arm_bus.hpp"
#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/joint_drives.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {

using board::ArmDrives;
using board::BusLayout;
using board::describe_facade_error;
using board::end_run_on_bus;
using board::facade_config;
using board::facade_error;
using board::FacadeError;
using board::increments_per_rad;
using board::kEndOfRunControlwords;
using board::parse_bus_layout;

// The emulated drive of joint j and the sensor node, with the node-IDs of the facade's
// configuration `net` (the bus file's, or the defaults: joint j is node j + 1, the sensor
// node 8) and the drive data of `d`: both ends of the bus from the same data.
emulated::DriveConfig drive_config(const hal::JointDrivesConfig& net, const ArmDrives& d,
                                   std::size_t j);
emulated::SensorConfig sensor_config(const hal::JointDrivesConfig& net);

// The nodes' side of the plant: the measurement of this cycle (what the drives and the
// sensor sample at a SYNC), the torque the drives apply.
class MeasurementIo final : public emulated::JointPlantIo, public emulated::TipForceSource {
 public:
  Measurement m;
  Vec7 applied = Vec7::Zero();
  [[nodiscard]] double position(int j) const override { return m.q[j]; }
  [[nodiscard]] double velocity(int j) const override { return m.qd[j]; }
  [[nodiscard]] double torque(int j) const override { return applied[j]; }
  void set_torque(int j, double t) override { applied[j] = t; }
  [[nodiscard]] std::array<double, 3> tip_force() const override {
    return {m.tip_force[0], m.tip_force[1], m.tip_force[2]};
  }
};

}  // namespace lwrctl::sim
