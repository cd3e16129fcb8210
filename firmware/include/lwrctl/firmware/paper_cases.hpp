#pragma once
// The paper's three experiments (Karami et al. 2019, section 5) as task stacks, with
// the defaults tuned for them. Nothing in the generic controller refers to these
// types: they are ordinary stacks that specialize StackDefaults (config.hpp).
#include <array>
#include <cstdint>
#include <numbers>

#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/projection.hpp"
#include "lwrctl/firmware/task_stack.hpp"

namespace lwrctl::firmware {

// Case I: level 1 = force z + position x, y at the tool tip; level 2 = x, y of the
// wrist point; level 3 = null-space compliance (n_r = 2).
using CaseI = TaskStack<Level<ForceTask<axis::kZ>, PositionTask<TaskPoint::kToolTip, axis::kXY>>,
                        Level<PositionTask<TaskPoint::kWrist, axis::kXY>>>;
// Case II: level 1 = tool orientation (3 rows) + x, y of the wrist point; level 2 =
// z of the tool tip; level 3 = compliance (n_r = 1).
using CaseII = TaskStack<Level<OrientationTask, PositionTask<TaskPoint::kWrist, axis::kXY>>,
                         Level<PositionTask<TaskPoint::kToolTip, axis::kZ>>>;
// Case III: level 1 = x, y, z of the tool tip; level 2 = x, y of the wrist point;
// level 3 = compliance (n_r = 2).
using CaseIII = TaskStack<Level<PositionTask<TaskPoint::kToolTip, axis::kXYZ>>,
                          Level<PositionTask<TaskPoint::kWrist, axis::kXY>>>;

// Ott column sets (bit j = joint j+1), chosen by a sampling study of the worst
// sigma_min(J_a) / sigma_min(J) over each case's workspace (docs/controller.md).
// Cases I and III: {1,2,4} and {1,2,4,5,6}; q_d = ready_pose(), the paper's.
template <>
struct StackDefaults<CaseI> : GenericStackDefaults<CaseI> {
  [[nodiscard]] static constexpr std::array<std::uint8_t, 2> ott_columns() noexcept {
    return {0x0B, 0x3B};
  }
};
template <>
struct StackDefaults<CaseIII> : GenericStackDefaults<CaseIII> {
  [[nodiscard]] static constexpr std::array<std::uint8_t, 2> ott_columns() noexcept {
    return {0x0B, 0x3B};
  }
};
// Case II: {1,2,4,5,7} and {1,2,4,5,6,7}; the paper's q_d with the wrist turned
// (q5 = 30 deg, q6 = -60 deg).
template <>
struct StackDefaults<CaseII> : GenericStackDefaults<CaseII> {
  [[nodiscard]] static Vec7 null_space_q_d() noexcept {
    constexpr double pi = std::numbers::pi;
    return (Vec7() << 0, pi / 6, 0, -pi / 2, pi / 6, -pi / 3, 0).finished();
  }
  [[nodiscard]] static constexpr std::array<std::uint8_t, 2> ott_columns() noexcept {
    return {0x5B, 0x7B};
  }
};

// The projection chain of each case is compiled once, with its controller, into
// lwrctl_firmware (firmware/src/controller_case_*.cpp); tests that call project()
// directly link it instead of instantiating it again.
extern template void project<CaseI>(const BasisConfig<CaseI::kMainLevels>&, const DlsConfig&,
                                    Projection<CaseI>&, ChainOutputs) noexcept;
extern template void project<CaseII>(const BasisConfig<CaseII::kMainLevels>&, const DlsConfig&,
                                     Projection<CaseII>&, ChainOutputs) noexcept;
extern template void project<CaseIII>(const BasisConfig<CaseIII::kMainLevels>&, const DlsConfig&,
                                      Projection<CaseIII>&, ChainOutputs) noexcept;

}  // namespace lwrctl::firmware
