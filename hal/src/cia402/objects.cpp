#include "lwrctl/hal/cia402/objects.hpp"

// The torque scaling of 0x6071 / 0x6077 and 0x2071 / 0x2077 is inline in objects.hpp (every
// joint's torque is encoded and decoded in every cycle); this unit checks its constants.
namespace lwrctl::hal::cia402 {

static_assert(detail::kMnmPerNm * detail::kPerMillePerUnit == 1000.0 * 1000.0,
              "per_mille_to_torque divides by the same 1e6");
static_assert(detail::kFinePerNm == 1000.0 * static_cast<double>(kFineTorqueUnitsPerMnm),
              "fine_to_torque divides by the same 1e4");

}  // namespace lwrctl::hal::cia402
