#include "lwrctl/sim/description.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>

namespace lwrctl::sim {
namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& field,
                       const std::string& what) {
  throw std::runtime_error(file.string() + ": field '" + field + "': " + what);
}

const json& at(const std::filesystem::path& file, const json& j, const std::string& key,
               const std::string& where) {
  if (!j.is_object() || !j.contains(key)) fail(file, where + key, "missing");
  return j.at(key);
}

double number(const std::filesystem::path& file, const json& j, const std::string& field) {
  if (!j.is_number()) fail(file, field, "expected a number");
  return j.get<double>();
}

// "pi/2", "-pi/2", "0", "pi" or a plain number.
double angle(const std::filesystem::path& file, const json& j, const std::string& field) {
  if (j.is_number()) return j.get<double>();
  if (!j.is_string()) fail(file, field, "expected a number or a text like \"pi/2\"");
  const std::string s = j.get<std::string>();
  constexpr double pi = std::numbers::pi;
  if (s == "0") return 0.0;
  if (s == "pi") return pi;
  if (s == "-pi") return -pi;
  if (s == "pi/2") return pi / 2;
  if (s == "-pi/2") return -pi / 2;
  fail(file, field, "unsupported angle text '" + s + "'");
}

Vec3 vec3(const std::filesystem::path& file, const json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 3) fail(file, field, "expected an array of 3 numbers");
  Vec3 v;
  for (int i = 0; i < 3; ++i)
    v[i] = number(file, j[static_cast<std::size_t>(i)], field + "[" + std::to_string(i) + "]");
  return v;
}

Vec7 vec7(const std::filesystem::path& file, const json& j, const std::string& field, double scale) {
  if (!j.is_array() || j.size() != 7) fail(file, field, "expected an array of 7 numbers");
  Vec7 v;
  for (int i = 0; i < 7; ++i)
    v[i] = scale * number(file, j[static_cast<std::size_t>(i)], field + "[" + std::to_string(i) + "]");
  return v;
}

Mat4 dh_transform(const DhRow& r, double q) {
  const double th = q + r.theta_offset;
  const double ct = std::cos(th), st = std::sin(th), ca = std::cos(r.alpha), sa = std::sin(r.alpha);
  Mat4 t;
  t << ct, -st * ca, st * sa, r.a * ct,  //
      st, ct * ca, -ct * sa, r.a * st,   //
      0, sa, ca, r.d,                    //
      0, 0, 0, 1;
  return t;
}

}  // namespace

std::filesystem::path source_dir() { return std::filesystem::path(LWRCTL_SOURCE_DIR).lexically_normal(); }
std::filesystem::path default_description_path() { return source_dir() / "model" / "lwr4.json"; }

RobotDescription load_description(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open the robot parameter file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::runtime_error(file.string() + ": not valid JSON: " + e.what());
  }
  RobotDescription d;
  const json& dh = at(file, j, "dh", "");
  if (!dh.is_array() || dh.size() != 7) fail(file, "dh", "expected an array of 7 rows");
  for (std::size_t i = 0; i < 7; ++i) {
    const std::string w = "dh[" + std::to_string(i) + "].";
    d.dh[i].a = number(file, at(file, dh[i], "a", w), w + "a");
    d.dh[i].d = number(file, at(file, dh[i], "d", w), w + "d");
    d.dh[i].alpha = angle(file, at(file, dh[i], "alpha", w), w + "alpha");
    d.dh[i].theta_offset = angle(file, at(file, dh[i], "theta_offset", w), w + "theta_offset");
  }
  const json& links = at(file, j, "links", "");
  if (!links.is_array() || links.size() != 7) fail(file, "links", "expected an array of 7 links");
  for (std::size_t i = 0; i < 7; ++i) {
    const std::string w = "links[" + std::to_string(i) + "].";
    LinkDescription& l = d.links[i];
    l.name = links[i].value("name", "link" + std::to_string(i + 1));
    l.mass = number(file, at(file, links[i], "mass", w), w + "mass");
    if (!(l.mass > 0)) fail(file, w + "mass", "must be positive");
    l.com = vec3(file, at(file, links[i], "com", w), w + "com");
    const json& in_j = at(file, links[i], "inertia_about_com", w);
    const std::string wi = w + "inertia_about_com.";
    auto comp = [&](const char* k) { return number(file, at(file, in_j, k, wi), wi + k); };
    const double xx = comp("xx"), yy = comp("yy"), zz = comp("zz"), xy = comp("xy"), xz = comp("xz"),
                 yz = comp("yz");
    l.inertia_about_com << xx, xy, xz, xy, yy, yz, xz, yz, zz;
    const json& g = at(file, links[i], "geometry", w);
    l.radius = number(file, at(file, g, "radius", w + "geometry."), w + "geometry.radius");
    l.length = number(file, at(file, g, "length", w + "geometry."), w + "geometry.length");
  }
  d.tool_tip_in_flange = vec3(file, at(file, j, "tool_tip_in_flange", ""), "tool_tip_in_flange");
  d.gravity = vec3(file, at(file, j, "gravity", ""), "gravity");
  const json& lim = at(file, j, "limits", "");
  constexpr double deg = std::numbers::pi / 180.0;
  d.q_max = vec7(file, at(file, lim, "position_deg", "limits."), "limits.position_deg", deg);
  d.q_min = -d.q_max;
  d.qd_max = vec7(file, at(file, lim, "velocity_deg_s", "limits."), "limits.velocity_deg_s", deg);
  d.tau_max = vec7(file, at(file, lim, "torque_nm", "limits."), "limits.torque_nm", 1.0);
  return d;
}

std::array<Mat4, kJoints + 1> dh_forward(const RobotDescription& d, const Vec7& q) {
  std::array<Mat4, kJoints + 1> t;
  t[0].setIdentity();
  for (std::size_t i = 0; i < 7; ++i) t[i + 1] = t[i] * dh_transform(d.dh[i], q[static_cast<Eigen::Index>(i)]);
  return t;
}

Vec7 static_gravity_torque(const RobotDescription& d, const Vec7& q) {
  const auto t = dh_forward(d, q);
  std::array<Vec3, 7> c;
  for (std::size_t k = 0; k < 7; ++k)
    c[k] = t[k + 1].block<3, 3>(0, 0) * d.links[k].com + t[k + 1].block<3, 1>(0, 3);
  Vec7 g = Vec7::Zero();
  for (std::size_t i = 0; i < 7; ++i) {
    const Vec3 z = t[i].block<3, 1>(0, 2), o = t[i].block<3, 1>(0, 3);
    for (std::size_t k = i; k < 7; ++k)
      g[static_cast<Eigen::Index>(i)] -= d.links[k].mass * d.gravity.dot(z.cross(c[k] - o));
  }
  return g;
}

}  // namespace lwrctl::sim
