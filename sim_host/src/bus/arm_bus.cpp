#include "bus/arm_bus.hpp"

namespace lwrctl::sim {

emulated::DriveConfig drive_config(const ArmDrives& d, std::size_t j) {
  emulated::DriveConfig c{};
  c.node = hal::JointDrivesConfig{}.node[j];
  c.joint = static_cast<int>(j);
  c.rated_torque_mnm = board::rated_torque_mnm(d, j);
  c.encoder_increments = d.encoder_increments;
  c.gear_ratio = d.gear_ratio;
  return c;
}

emulated::SensorConfig sensor_config() {
  emulated::SensorConfig c{};
  c.node = hal::JointDrivesConfig{}.sensor.node;
  return c;
}

}  // namespace lwrctl::sim
