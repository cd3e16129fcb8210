#pragma once
// The robot as described by model/lwr4.json, read at run time (host code) with the shared
// reader lwrctl_model_file (model/file/). The Bullet plant is built from this,
// independently of the generated model in model/gen/.
#include <Eigen/Dense>
#include <array>
#include <filesystem>
#include <string>

namespace lwrctl::sim {

using Vec3 = Eigen::Matrix<double, 3, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec7 = Eigen::Matrix<double, 7, 1>;
using Mat3 = Eigen::Matrix<double, 3, 3>;
using Mat4 = Eigen::Matrix<double, 4, 4>;
using Mat67 = Eigen::Matrix<double, 6, 7>;

inline constexpr int kJoints = 7;

struct DhRow {
  double a = 0, alpha = 0, d = 0, theta_offset = 0;
};

struct LinkDescription {
  std::string name;
  double mass = 0;
  Vec3 com = Vec3::Zero();                // DH frame i
  Mat3 inertia_about_com = Mat3::Zero();  // DH frame i, about the COM
  double radius = 0, length = 0;          // collision cylinder (centred on the COM)
};

struct RobotDescription {
  std::array<DhRow, kJoints> dh;
  std::array<LinkDescription, kJoints> links;
  Vec3 tool_tip_in_flange = Vec3::Zero();
  Vec3 gravity = Vec3(0, 0, -9.81);
  Vec7 q_min, q_max, qd_max, tau_max;
};

// Parses the parameter file (model_file::read_params_file, plus the collision geometry the
// plant needs); throws std::runtime_error naming the file and field.
RobotDescription load_description(const std::filesystem::path& file);
// model/lwr4.json of the source tree this binary was built from.
std::filesystem::path default_description_path();
std::filesystem::path source_dir();
// The committed bus file (firmware/boards/linux/config/bus_two_fd.json): the default of
// lwrctl-ctrl's and `lwrctl-sim plant`'s --bus.
std::filesystem::path default_bus_file();

// Standard DH forward kinematics straight from the table (the sim's own, so tests can
// check both Bullet and the generated model against it). T[0] = base, T[i] = DH frame i.
std::array<Mat4, kJoints + 1> dh_forward(const RobotDescription&, const Vec7& q);

// Independent gravity torque from the DH frames and link COMs: g_i = -sum_{k>=i}
// m_k gravity . (z_{i-1} x (c_k - o_{i-1})); the torque that holds the arm still.
Vec7 static_gravity_torque(const RobotDescription&, const Vec7& q);

}  // namespace lwrctl::sim
