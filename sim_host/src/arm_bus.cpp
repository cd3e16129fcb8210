#include "arm_bus.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

namespace lwrctl::sim {

BusLayout parse_bus_layout(const std::string& name) {
  if (name == "two-fd") return {2, hal::cia301::PdoFormat::kFdBrs};
  if (name == "one-fd") return {1, hal::cia301::PdoFormat::kFdBrs};
  if (name == "one-classic") return {1, hal::cia301::PdoFormat::kClassic};
  throw std::invalid_argument("bus layout: expected two-fd, one-fd or one-classic, got '" +
                              name.substr(0, 40) + "'");
}

double increments_per_rad(const ArmDrives& d) {
  return static_cast<double>(d.encoder_increments) * static_cast<double>(d.gear_ratio) /
         (2.0 * std::numbers::pi);
}

emulated::DriveConfig drive_config(const ArmDrives& d, std::size_t j) {
  emulated::DriveConfig c{};
  c.node = hal::JointDrivesConfig{}.node[j];
  c.joint = static_cast<int>(j);
  c.rated_torque_mnm = static_cast<std::uint32_t>(
      std::llround(d.rated_torque[static_cast<Eigen::Index>(j)] * 1000.0));
  c.encoder_increments = d.encoder_increments;
  c.gear_ratio = d.gear_ratio;
  return c;
}

emulated::SensorConfig sensor_config() {
  emulated::SensorConfig c{};
  c.node = hal::JointDrivesConfig{}.sensor.node;
  return c;
}

hal::JointDrivesConfig facade_config(const ArmDrives& d, const BusLayout& layout, double dt,
                                     hal::TorqueObject torque_object) {
  hal::JointDrivesConfig c{};
  if (layout.buses == 1) c = hal::single_bus(c);
  c.pdo_format = layout.pdo_format;
  const double k = increments_per_rad(d);
  for (std::size_t j = 0; j < hal::kJointCount; ++j) {
    c.rated_torque_mnm[j] = drive_config(d, j).rated_torque_mnm;
    c.increments_per_rad[j] = k;
    c.velocity_units_per_rad_s[j] = k;  // 0x606C in increments/s
  }
  c.cycle_ns = static_cast<std::uint64_t>(std::llround(dt * 1e9));
  c.torque_object = torque_object;
  return c;
}

namespace {
const char* error_name(hal::DrivesError e) {
  switch (e) {
    case hal::DrivesError::kNone:
      return "none";
    case hal::DrivesError::kSdoAbort:
      return "SDO abort";
    case hal::DrivesError::kSdoTimeout:
      return "SDO timeout";
    case hal::DrivesError::kSdoProtocol:
      return "SDO protocol error";
    case hal::DrivesError::kHeartbeatLost:
      return "heartbeat lost";
    case hal::DrivesError::kDriveFault:
      return "drive fault";
    case hal::DrivesError::kActivateTimeout:
      return "activation timeout";
    case hal::DrivesError::kPortError:
      return "port error";
    case hal::DrivesError::kWrongDevice:
      return "wrong device type";
    case hal::DrivesError::kNodeNotOperational:
      return "node not operational";
  }
  return "unknown";
}
}  // namespace

std::string describe_facade_error(const hal::JointDrives& jd) {
  char b[200];
  const std::size_t j = jd.error_joint();
  const hal::JointDrivesConfig layout{};
  const std::uint8_t node = j < hal::kJointCount ? layout.node[j] : layout.sensor.node;
  if (j < hal::kJointCount) {
    std::snprintf(b, sizeof b, "%s, joint %zu (node %u, last EMCY 0x%04X, SDO abort 0x%08X)",
                  error_name(jd.error()), j + 1, static_cast<unsigned>(node),
                  static_cast<unsigned>(jd.emcy().last(node).code),
                  static_cast<unsigned>(jd.abort_code()));
  } else {
    std::snprintf(b, sizeof b, "%s, force sensor (node %u, last EMCY 0x%04X, SDO abort 0x%08X)",
                  error_name(jd.error()), static_cast<unsigned>(node),
                  static_cast<unsigned>(jd.emcy().last(node).code),
                  static_cast<unsigned>(jd.abort_code()));
  }
  return b;
}

}  // namespace lwrctl::sim
