#pragma once
// The arm's CANopen network as both ends see it: the drives' data (encoder, gear, rated
// torque) and the facade's configuration built from them. The in-process canopen
// transport, `lwrctl-sim plant` (the emulated nodes on SocketCAN) and `lwrctl-ctrl` (the
// facade on SocketCAN) all take it from here, so the two processes agree on scaling and
// layout without either peeking into the other.
#include <string>

#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/joint_drives.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {

// The drives of the arm (docs/hal.md "Drive object dictionary"): 0x608F encoder
// increments per motor revolution, 0x6091 gear ratio, 0x6076 rated torque = the joint's
// torque limit of the robot file (so 0x6072 = 1000 per mille clamps there).
struct ArmDrives {
  std::uint32_t encoder_increments = 16384;
  std::uint32_t gear_ratio = 160;
  Vec7 rated_torque = Vec7::Constant(176.0);  // N m
};

// "two-fd" (default: joints 1-4 on bus 0, 5-7 and the sensor on bus 1, FD + BRS),
// "one-fd", "one-classic". std::invalid_argument for another name.
struct BusLayout {
  int buses = 2;
  hal::cia301::PdoFormat pdo_format = hal::cia301::PdoFormat::kFdBrs;
};
BusLayout parse_bus_layout(const std::string& name);

// Position (0x6064) and velocity (0x606C, increments/s) units per rad of the joint.
double increments_per_rad(const ArmDrives& d);

// The emulated drive of joint j (node j + 1) and the sensor node.
emulated::DriveConfig drive_config(const ArmDrives& d, std::size_t j);
emulated::SensorConfig sensor_config();

// The facade's configuration: layout, scaling, cycle, torque object.
hal::JointDrivesConfig facade_config(const ArmDrives& d, const BusLayout& layout, double dt,
                                     hal::TorqueObject torque_object);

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

// "drive fault, joint 4 (node 4, last EMCY 0x4310, SDO abort 0x00000000)" for a facade in kError.
std::string describe_facade_error(const hal::JointDrives& jd);

}  // namespace lwrctl::sim
