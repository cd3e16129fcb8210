#pragma once
// Emulated force sensor node (default node-ID 8): at every SYNC in operational it
// samples the tip force (TipForceSource), quantizes it to INTEGER32 mN per axis,
// saturates it at the measuring range 0x2102 (status 0x2101 bit 0) and sends
// TPDO1 (Fx, Fy) and TPDO2 (Fz, status). Dictionary: docs/hal.md.
#include <cstdint>
#include <string>

#include "lwrctl/emulated/node.hpp"
#include "lwrctl/emulated/plant_io.hpp"

namespace lwrctl::emulated {

namespace sensor_od {
inline constexpr std::uint16_t kForce = 0x2100;  // sub 1..3: INTEGER32 mN
inline constexpr std::uint16_t kStatus =
    0x2101;  // UNSIGNED8: bit 0 saturated, bit 1 sample not finite
inline constexpr std::uint16_t kRange = 0x2102;  // UNSIGNED32 mN
}  // namespace sensor_od

struct SensorConfig {
  std::string eds{};  // CiA 306 EDS file; empty: firmware/boards/linux/config/lwrctl_ft_sensor.eds
  std::uint8_t node{8};
  std::uint32_t range_mn{500'000};  // 0x2102, over the EDS default: 500 N
};

class EmulatedForceSensor final : public Node {
 public:
  EmulatedForceSensor(can::Port& port, TipForceSource& source, const SensorConfig& cfg);

 private:
  void on_sync_sample(std::uint64_t now_ns) noexcept override;
  void on_sync_apply(std::uint64_t) noexcept override {}
  TipForceSource* source_;
};

}  // namespace lwrctl::emulated
