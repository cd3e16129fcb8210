#include "lwrctl/board/arm_bus.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"

namespace lwrctl::board {

BusLayout parse_bus_layout(const std::string& name) {
  if (name == "two-fd") return {2, hal::cia301::PdoFormat::kFdBrs};
  if (name == "one-fd") return {1, hal::cia301::PdoFormat::kFdBrs};
  if (name == "one-classic") return {1, hal::cia301::PdoFormat::kClassic};
  throw std::invalid_argument("bus layout: expected two-fd, one-fd or one-classic, got '" +
                              name.substr(0, 40) + "'");
}

double increments_per_rad(const ArmDrives& d, std::size_t j) {
  return static_cast<double>(d.encoder_increments[j]) * static_cast<double>(d.gear_ratio[j]) /
         (2.0 * std::numbers::pi);
}

std::uint32_t rated_torque_mnm(const ArmDrives& d, std::size_t j) {
  return static_cast<std::uint32_t>(
      std::llround(d.rated_torque[static_cast<Eigen::Index>(j)] * 1000.0));
}

hal::TorqueObject parse_torque_object(const std::string& name) {
  if (name == "fine") return hal::TorqueObject::kTargetTorqueFine;
  if (name == "per-mille") return hal::TorqueObject::kTargetTorquePerMille;
  throw std::invalid_argument("torque object: expected fine or per-mille, got '" +
                              name.substr(0, 40) + "'");
}

hal::JointDrivesConfig facade_config(const ArmDrives& d, const BusLayout& layout, double dt,
                                     hal::TorqueObject torque_object) {
  hal::JointDrivesConfig c{};
  if (layout.buses == 1) c = hal::single_bus(c);
  c.pdo_format = layout.pdo_format;
  for (std::size_t j = 0; j < hal::kJointCount; ++j) {
    const double k = increments_per_rad(d, j);
    c.rated_torque_mnm[j] = rated_torque_mnm(d, j);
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

FacadeError facade_error(const hal::JointDrives& jd) {
  FacadeError e;
  e.error = jd.error();
  e.slot = jd.error_joint();
  const hal::JointDrivesConfig& layout = jd.config();
  e.node = e.slot < hal::kJointCount ? layout.node[e.slot] : layout.sensor.node;
  e.last_emcy = jd.emcy().last(e.node).code;
  e.abort_code = jd.abort_code();
  e.step = jd.config_failure();
  return e;
}

std::string describe_facade_error(const FacadeError& e) {
  char who[64];
  if (e.slot < hal::kJointCount) {
    std::snprintf(who, sizeof who, "joint %zu (node %u", e.slot + 1, static_cast<unsigned>(e.node));
  } else {
    std::snprintf(who, sizeof who, "force sensor (node %u", static_cast<unsigned>(e.node));
  }
  char b[320];
  const hal::ConfigFailure& s = e.step;
  switch (e.error) {
    case hal::DrivesError::kSdoAbort:
    case hal::DrivesError::kSdoTimeout:
    case hal::DrivesError::kSdoProtocol: {
      // The object of the transfer, the abort code and its CiA 301 Table 22 name.
      char what[64];
      if (s.upload) {
        std::snprintf(what, sizeof what, "read of 0x%04X:%02X", static_cast<unsigned>(s.index),
                      static_cast<unsigned>(s.sub));
      } else {
        std::snprintf(what, sizeof what, "write of 0x%04X:%02X = 0x%08X",
                      static_cast<unsigned>(s.index), static_cast<unsigned>(s.sub),
                      static_cast<unsigned>(s.value));
      }
      const char* how = e.error == hal::DrivesError::kSdoAbort ? "refused with"
                        : e.error == hal::DrivesError::kSdoTimeout
                            ? "not answered in time, aborted with"
                            : "answered out of protocol, aborted with";
      std::snprintf(b, sizeof b, "%s, %s): %s %s 0x%08X (%s)", error_name(e.error), who, what, how,
                    static_cast<unsigned>(e.abort_code), hal::cia301::sdo_abort_name(e.abort_code));
      return b;
    }
    case hal::DrivesError::kWrongDevice:
      std::snprintf(
          b, sizeof b, "%s, %s): 0x%04X:%02X read 0x%08X, expected 0x%0*X in the bits 0x%08X",
          error_name(e.error), who, static_cast<unsigned>(s.index), static_cast<unsigned>(s.sub),
          static_cast<unsigned>(s.value), s.mask <= 0xFFFFu ? 4 : 8,
          static_cast<unsigned>(s.expected), static_cast<unsigned>(s.mask));
      return b;
    default:
      std::snprintf(b, sizeof b, "%s, %s, last EMCY 0x%04X)", error_name(e.error), who,
                    static_cast<unsigned>(e.last_emcy));
      return b;
  }
}

std::string describe_facade_error(const hal::JointDrives& jd) {
  return describe_facade_error(facade_error(jd));
}

bool end_run_on_bus(hal::JointDrives& jd, std::span<hal::can::Port* const> ports,
                    std::uint64_t now_ns, const std::function<std::uint64_t()>& next_cycle,
                    int max_cycles) {
  const std::array<double, hal::kJointCount> zero{};
  hal::JointFeedback fb{};
  if (jd.deactivate(now_ns) == hal::Status::kOk) {
    for (int i = 0; i < max_cycles && jd.state() == hal::DrivesState::kDeactivating; ++i) {
      const std::uint64_t now = next_cycle();
      (void)jd.read(now, fb);
      (void)jd.write(now, zero);
    }
  }
  const bool disabled = jd.state() == hal::DrivesState::kInactive;
  for (hal::can::Port* p : ports) {
    hal::can::Frame f{};
    if (hal::cia301::encode_nmt(hal::cia301::NmtCommand::kStop, 0, f) == hal::Status::kOk)
      (void)p->send(f);
  }
  return disabled;
}

}  // namespace lwrctl::board
