#pragma once
// The robot parameter file model/lwr4.json read at run time into a plain struct (host
// code: allocates, throws). The one C++ reader of the file, shared by the model tests'
// KDL reference (tests/model), the control-cycle reference (bench/step/reference) and the
// Bullet simulation (sim_host); the embedded model reads nothing at run time (model/gen/
// is generated from the same file by model/generator/generate.py).
//
// The file (docs/model.md): standard DH, T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i);
// each link's com and inertia_about_com in DH frame i; symmetric joint limits in degrees.
// Angles (alpha, theta_offset) are numbers [rad] or texts "0", "pi", "-pi/2", "pi/4", ...
// Optional, with the generator's defaults: theta_offset (0), a link's name ("link<i>"),
// a link's geometry (used by the simulation only). Everything else is required.
#include <array>
#include <filesystem>
#include <optional>
#include <string>

namespace lwrctl::model_file {

inline constexpr std::size_t kJoints = 7;

using Vec3 = std::array<double, 3>;
using Vec7 = std::array<double, kJoints>;

struct DhRow {
  double a = 0.0;             // [m]
  double alpha = 0.0;         // [rad]
  double d = 0.0;             // [m]
  double theta_offset = 0.0;  // [rad]
};

// Inertia tensor about the link's centre of mass, DH frame i axes [kg m^2].
struct Inertia {
  double xx = 0.0, yy = 0.0, zz = 0.0, xy = 0.0, xz = 0.0, yz = 0.0;
};

// Collision shape of the simulation (a cylinder centred on the com).
struct Geometry {
  std::string shape;
  double radius = 0.0, length = 0.0;  // [m]
};

struct Link {
  std::string name;
  double mass = 0.0;  // [kg], > 0
  Vec3 com{};         // centre of mass in DH frame i [m]
  Inertia inertia_about_com{};
  std::optional<Geometry> geometry;
};

// Converted to SI; the file gives degrees. The position limits are symmetric:
// q_min = -q_max. Every entry is > 0.
struct Limits {
  Vec7 q_max{};    // [rad]
  Vec7 qd_max{};   // [rad/s]
  Vec7 tau_max{};  // [N m]
};

struct ParamsFile {
  std::string name;  // the file's "name" (empty if absent)
  std::array<DhRow, kJoints> dh{};
  std::array<Link, kJoints> links{};
  Vec3 tool_tip_in_flange{};  // tool tip in DH frame 7 (the flange) [m]
  Vec3 gravity{};             // base frame [m/s^2]
  Limits limits{};
};

// Reads and checks the file. Throws std::runtime_error "<file>: field '<field>': <what>"
// (or "<file>: cannot open ..." / "<file>: not valid JSON: ...").
[[nodiscard]] ParamsFile read_params_file(const std::filesystem::path& file);

// model/lwr4.json of the source tree this library was built from.
[[nodiscard]] std::filesystem::path default_params_path();

// An angle of the file: a number [rad] or a text "[-]pi[/n]", "[-]k*pi[/n]" or a plain
// number ("0", "1.5"). Throws std::runtime_error (the text) if it is neither.
[[nodiscard]] double parse_angle_text(const std::string& text);

}  // namespace lwrctl::model_file
