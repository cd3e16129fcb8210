#pragma once
// Fixed-size types shared by model/, firmware/ and the host code (docs/architecture.md).
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

namespace lwrctl::model {

inline constexpr std::size_t kNumJoints = 7;
// Link frames 1..7 (DH frames) and the tool tip.
inline constexpr std::size_t kNumFrames = 8;

using Vec3 = Eigen::Matrix<double, 3, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec7 = Eigen::Matrix<double, 7, 1>;
using Mat3 = Eigen::Matrix<double, 3, 3>;
using Mat7 = Eigen::Matrix<double, 7, 7>;
using Mat67 = Eigen::Matrix<double, 6, 7>;

enum class Joint : std::uint8_t { k1, k2, k3, k4, k5, k6, k7 };

// Index = position in Workspace::frame. kLink<i> is standard-DH frame i, which is
// attached to link i and moves with joints 1..i.
enum class Frame : std::uint8_t {
  kLink1,
  kLink2,
  kLink3,
  kLink4,
  kLink5,
  kLink6,
  kLink7,
  kTool,
  kFlange = kLink7,  // DH frame 7 (d7 = 0.078 m)
  kWrist = kLink5,   // origin of DH frame 5, "end of link 5" in the paper
};

[[nodiscard]] constexpr std::size_t index(Joint j) noexcept { return static_cast<std::size_t>(j); }
[[nodiscard]] constexpr std::size_t index(Frame f) noexcept { return static_cast<std::size_t>(f); }

}  // namespace lwrctl::model
