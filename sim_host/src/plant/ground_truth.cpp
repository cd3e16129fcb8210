#include "plant/ground_truth.hpp"

#include <cmath>

namespace lwrctl::sim {

namespace fw = lwrctl::firmware;

bool TaskLayout::has_force_task() const {
  for (const fw::TaskSpec& s : specs)
    if (s.kind == fw::TaskKind::kForce) return true;
  return false;
}

bool TruthSample::finite() const {
  for (const Vec3& e : task_error)
    if (!e.allFinite()) return false;
  for (const double e : task_error_norm)
    if (!std::isfinite(e)) return false;
  return quat.coeffs().allFinite() && f_tip.allFinite() && tau_ext.allFinite() &&
         std::isfinite(contact_torque) && q.allFinite();
}

GroundTruth::GroundTruth(const RobotDescription& desc, TaskLayout layout)
    : tool_tip_in_flange_(desc.tool_tip_in_flange), layout_(std::move(layout)) {
  s_.task_error.assign(layout_.size(), Vec3::Zero());
  s_.task_error_norm.assign(layout_.size(), 0.0);
}

const TruthSample& GroundTruth::update(const Plant& plant) {
  const Pose flange = plant.frame(7);
  fw::TaskState state;
  state.p_tip = plant.tool_tip();
  state.p_wrist = plant.frame(5).p;
  state.R_tool = flange.R;
  state.f_tip = -plant.contact_force_on_tool();  // robot on environment
  s_.f_tip = state.f_tip;
  // Eq. 1: f_f (the intentional part, along the axes Config::contact_force names) and
  // the accidental rest, e.g. tangential friction at the tip, which belongs to tau_ext.
  s_.f_intentional =
      fw::intentional_contact_force(layout_.contact_force, layout_.force_axes, state.f_tip);
  const Eigen::Matrix<double, 3, 7> J_tip =
      plant.point_jacobian(7, tool_tip_in_flange_).topRows<3>();
  // A force F on the robot gives tau_ext = -J^T F; the robot's force on the environment is -F.
  s_.tau_ext = plant.tau_ext_pushes() + plant.tau_other_contacts() +
               J_tip.transpose() * (state.f_tip - s_.f_intentional);
  s_.contact_torque = safe_norm(Vec7(J_tip.transpose() * s_.f_intentional));
  // An impactor on the tool: its force on the robot F is in the sensor's f_tip as -F.
  s_.tau_ext_impacts_seen =
      plant.tau_ext_impacts() -
      J_tip.transpose() * fw::intentional_contact_force(layout_.contact_force, layout_.force_axes,
                                                        Vec3(-plant.impact_force_on_tool()));
  s_.quat = Eigen::Quaterniond(1, 0, 0, 0);
  for (std::size_t i = 0; i < layout_.size(); ++i) {
    const fw::TaskSpec& spec = layout_.specs[i];
    const fw::TaskTarget& target = layout_.targets[i];
    if (spec.kind == fw::TaskKind::kOrientation)
      s_.quat = fw::orientation_error_quaternion(target.R_d, state.R_tool);
    s_.task_error[i] = fw::task_error(spec, target, state);
    s_.task_error_norm[i] = safe_norm(s_.task_error[i]);
  }
  s_.q = plant.q();
  s_.qd = plant.qd();
  return s_;
}

}  // namespace lwrctl::sim
