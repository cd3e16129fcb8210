#pragma once
// Ground truth of one cycle: the firmware's own error definitions (task_law.hpp:
// task_error, orientation_error_quaternion, intentional_contact_force) applied to the
// PLANT's true state, not to the controller's view of itself.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <vector>

#include "lwrctl/firmware/task_law.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {

// |v|: Eigen's norm(), or where its square sum overflows the slower stableNorm() (the
// same value for every ordinary vector, so the statistics are unchanged by it).
template <class V>
[[nodiscard]] double safe_norm(const V& v) {
  const double n = v.norm();
  return std::isfinite(n) ? n : v.stableNorm();
}

// The task stack at run time: what the statistics and the output need to know of the
// compile-time Stack (flat task order, as Config::tasks and Output::task_error).
struct TaskLayout {
  std::vector<firmware::TaskSpec> specs;
  std::vector<firmware::TaskTarget> targets;  // as configured
  firmware::ContactForce contact_force = firmware::ContactForce::kOff;
  std::uint8_t force_axes = 0;  // Stack::kForceAxes
  [[nodiscard]] std::size_t size() const { return specs.size(); }
  [[nodiscard]] bool has_force_task() const;
};

struct TruthSample {
  std::vector<Vec3> task_error;  // layout of Output::task_error
  std::vector<double> task_error_norm;
  // Quaternion of R_d R_e^T of the (last) orientation task; identity without one.
  Eigen::Quaterniond quat{1, 0, 0, 0};
  Vec3 f_tip = Vec3::Zero();          // robot on environment, base frame [N]
  Vec3 f_intentional = Vec3::Zero();  // eq. 1: f_f, the part the controller feeds forward
  Vec7 tau_ext = Vec7::Zero();        // true accidental external torque (eq. 1 sign)
  double contact_torque = 0.0;        // |J_f^T f_f|: intentional contact, excluded (eq. 21)
  // The impactors' external torque as the residual can see it (eq. 1 sign): the plant's
  // tau_ext of the impacts less the share the controller takes for intentional contact
  // force, J_f^T f_f of the impactor's force on the tool (behind the tool's force sensor,
  // so in the sensed f_tip; along the force task's axes f_f takes it, eq. 1, and r
  // excludes it, eq. 21). Equal to the impacts' tau_ext without a force task.
  Vec7 tau_ext_impacts_seen = Vec7::Zero();
  Vec7 q = Vec7::Zero();   // true joint positions
  Vec7 qd = Vec7::Zero();  // true joint velocities
  [[nodiscard]] bool finite() const;
};

class GroundTruth {
 public:
  GroundTruth(const RobotDescription& desc, TaskLayout layout);
  const TruthSample& update(const Plant& plant);
  [[nodiscard]] const TaskLayout& layout() const { return layout_; }
  [[nodiscard]] const TruthSample& last() const { return s_; }

 private:
  Vec3 tool_tip_in_flange_;
  TaskLayout layout_;
  TruthSample s_;
};

}  // namespace lwrctl::sim
