#include "lwrctl/emulated/ft_sensor.hpp"

#include <cmath>

namespace lwrctl::emulated {

namespace {
constexpr std::uint32_t kDeviceTypeSensor = 0x00000194;  // CiA 404 measuring device
}

EmulatedForceSensor::EmulatedForceSensor(can::Port& port, TipForceSource& source, const SensorConfig& cfg)
    : Node(port, cfg.node, kDeviceTypeSensor), source_(&source) {
  const std::int64_t n = cfg.node;
  const std::int64_t i32min = -2147483648ll, i32max = 2147483647ll;
  add_pdo(false, 1, static_cast<std::uint32_t>(0x180 + n), true, 1,
          std::array<std::uint32_t, 2>{0x21000120u, 0x21000220u});
  add_pdo(false, 2, static_cast<std::uint32_t>(0x280 + n), true, 1,
          std::array<std::uint32_t, 2>{0x21000320u, 0x21010008u});
  add({sensor_od::kForce, 0, DataType::kU8, Access::kConst, false, 3, 3, 3, "tip force: highest sub", ""});
  add({sensor_od::kForce, 1, DataType::kI32, Access::kRo, true, i32min, i32max, 0, "tip force x", "mN"});
  add({sensor_od::kForce, 2, DataType::kI32, Access::kRo, true, i32min, i32max, 0, "tip force y", "mN"});
  add({sensor_od::kForce, 3, DataType::kI32, Access::kRo, true, i32min, i32max, 0, "tip force z", "mN"});
  add({sensor_od::kStatus, 0, DataType::kU8, Access::kRo, true, 0, 255, 0, "sensor status",
       "bit 0 saturated, bit 1 not finite"});
  add({sensor_od::kRange, 0, DataType::kU32, Access::kRw, false, 1, i32max, cfg.range_mn, "measuring range", "mN"});
  finish_dictionary();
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
    set_value(sensor_od::kForce, static_cast<std::uint8_t>(a + 1), static_cast<std::int64_t>(std::round(mn)));
  }
  set_value(sensor_od::kStatus, 0, status);
}

}  // namespace lwrctl::emulated
