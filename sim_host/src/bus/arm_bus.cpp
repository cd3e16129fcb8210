#include "bus/arm_bus.hpp"

namespace lwrctl::sim {

emulated::DriveConfig drive_config(const hal::JointDrivesConfig& net, const ArmDrives& d,
                                   std::size_t j) {
  emulated::DriveConfig c{};
  c.node = net.node[j];
  c.joint = static_cast<int>(j);
  c.rated_torque_mnm = board::rated_torque_mnm(d, j);
  c.encoder_increments = d.encoder_increments[j];
  c.gear_ratio = d.gear_ratio[j];
  return c;
}

emulated::SensorConfig sensor_config(const hal::JointDrivesConfig& net) {
  emulated::SensorConfig c{};
  c.node = net.sensor.node;
  return c;
}

}  // namespace lwrctl::sim
