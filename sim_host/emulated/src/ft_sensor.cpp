#include "lwrctl/emulated/ft_sensor.hpp"

#include <cmath>

namespace lwrctl::emulated {

EmulatedForceSensor::EmulatedForceSensor(can::Port& port, TipForceSource& source,
                                         const SensorConfig& cfg)
    : Node(port, cfg.node, load_node_eds(cfg.eds, "lwrctl_ft_sensor.eds")), source_(&source) {
  for (std::uint8_t a = 1; a <= 3; ++a) require(sensor_od::kForce, a, DataType::kI32);
  require(sensor_od::kStatus, 0, DataType::kU8);
  require(sensor_od::kRange, 0, DataType::kU32);
  set_default(sensor_od::kRange, 0, cfg.range_mn);  // this sensor's measuring range
}

void EmulatedForceSensor::on_sync_sample(std::uint64_t) noexcept {
  const std::array<double, 3> f = source_->tip_force();
  const auto range = static_cast<double>(value(sensor_od::kRange, 0));
  std::int64_t status = 0;
  for (std::uint8_t a = 0; a < 3; ++a) {
    double mn = f[a] * 1000.0;
    if (!std::isfinite(mn)) {
      mn = 0.0;
      status |= 2;
    } else if (std::fabs(mn) > range) {
      mn = std::copysign(range, mn);
      status |= 1;
    }
    set_value(sensor_od::kForce, static_cast<std::uint8_t>(a + 1),
              static_cast<std::int64_t>(std::round(mn)));
  }
  set_value(sensor_od::kStatus, 0, status);
}

}  // namespace lwrctl::emulated
