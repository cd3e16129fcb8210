#include "lwrctl/model_file/params_file.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>

#ifndef LWRCTL_MODEL_PARAMS_PATH
#error "LWRCTL_MODEL_PARAMS_PATH must name model/lwr4.json"
#endif

namespace lwrctl::model_file {
namespace {

using nlohmann::json;
using std::filesystem::path;

[[noreturn]] void fail(const path& file, const std::string& field, const std::string& what) {
  throw std::runtime_error(file.string() + ": field '" + field + "': " + what);
}

// j[key], where `where` is the field path of j ("", "dh[2].", ...).
const json& at(const path& file, const json& j, const std::string& key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) fail(file, where + key, "missing");
  return j.at(key);
}

double number(const path& file, const json& j, const std::string& field) {
  if (!j.is_number()) fail(file, field, "expected a number");
  return j.get<double>();
}

double positive(const path& file, const json& j, const std::string& field) {
  const double v = number(file, j, field);
  if (!(v > 0.0)) fail(file, field, "must be positive");
  return v;
}

double angle(const path& file, const json& j, const std::string& field) {
  if (j.is_number()) return j.get<double>();
  if (!j.is_string()) fail(file, field, "expected a number or a text like \"pi/2\"");
  try {
    return parse_angle_text(j.get<std::string>());
  } catch (const std::runtime_error& e) {
    fail(file, field, e.what());
  }
}

std::string text(const path& file, const json& j, const std::string& field) {
  if (!j.is_string()) fail(file, field, "expected a text");
  return j.get<std::string>();
}

Vec3 vec3(const path& file, const json& j, const std::string& field) {
  if (!j.is_array() || j.size() != 3) fail(file, field, "expected an array of 3 numbers");
  Vec3 v{};
  for (std::size_t i = 0; i < 3; ++i)
    v[i] = number(file, j[i], field + "[" + std::to_string(i) + "]");
  return v;
}

// Seven positive numbers times `scale` (degrees to radians: pi / 180, as the generator).
Vec7 limits7(const path& file, const json& j, const std::string& field, double scale) {
  if (!j.is_array() || j.size() != kJoints) fail(file, field, "expected an array of 7 numbers");
  Vec7 v{};
  for (std::size_t i = 0; i < kJoints; ++i)
    v[i] = scale * positive(file, j[i], field + "[" + std::to_string(i) + "]");
  return v;
}

// A plain number filling the whole text.
double whole_number(const std::string& s, const std::string& text) {
  std::size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(s, &used);
  } catch (const std::logic_error&) {  // invalid_argument, out_of_range
    used = 0;
  }
  if (s.empty() || used != s.size()) throw std::runtime_error("cannot parse angle '" + text + "'");
  return v;
}

}  // namespace

double parse_angle_text(const std::string& text) {
  std::string s = text;
  double sign = 1.0;
  if (!s.empty() && s[0] == '-') {
    sign = -1.0;
    s = s.substr(1);
  }
  const std::size_t pi_at = s.find("pi");
  if (pi_at == std::string::npos) return sign * whole_number(s, text);
  double value = std::numbers::pi;
  if (pi_at > 0) {  // "k*pi..."
    if (pi_at < 2 || s[pi_at - 1] != '*')
      throw std::runtime_error("cannot parse angle '" + text + "'");
    value *= whole_number(s.substr(0, pi_at - 1), text);
  }
  const std::string rest = s.substr(pi_at + 2);
  if (!rest.empty()) {
    if (rest[0] != '/') throw std::runtime_error("cannot parse angle '" + text + "'");
    value /= whole_number(rest.substr(1), text);
  }
  return sign * value;
}

std::filesystem::path default_params_path() {
  return std::filesystem::path(LWRCTL_MODEL_PARAMS_PATH).lexically_normal();
}

ParamsFile read_params_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open the robot parameter file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw std::runtime_error(file.string() + ": not valid JSON: " + e.what());
  }
  if (!j.is_object()) fail(file, "", "expected a JSON object");
  ParamsFile p;
  if (j.contains("name")) p.name = text(file, j.at("name"), "name");

  const json& dh = at(file, j, "dh", "");
  if (!dh.is_array() || dh.size() != kJoints) fail(file, "dh", "expected an array of 7 rows");
  for (std::size_t i = 0; i < kJoints; ++i) {
    const std::string w = "dh[" + std::to_string(i) + "].";
    const json& row = dh[i];
    DhRow& r = p.dh[i];
    r.a = number(file, at(file, row, "a", w), w + "a");
    r.alpha = angle(file, at(file, row, "alpha", w), w + "alpha");
    r.d = number(file, at(file, row, "d", w), w + "d");
    r.theta_offset = row.is_object() && row.contains("theta_offset")
                         ? angle(file, row.at("theta_offset"), w + "theta_offset")
                         : 0.0;
  }

  const json& links = at(file, j, "links", "");
  if (!links.is_array() || links.size() != kJoints)
    fail(file, "links", "expected an array of 7 links");
  for (std::size_t i = 0; i < kJoints; ++i) {
    const std::string w = "links[" + std::to_string(i) + "].";
    const json& lj = links[i];
    Link& l = p.links[i];
    l.name = lj.is_object() && lj.contains("name") ? text(file, lj.at("name"), w + "name")
                                                   : "link" + std::to_string(i + 1);
    l.mass = positive(file, at(file, lj, "mass", w), w + "mass");
    l.com = vec3(file, at(file, lj, "com", w), w + "com");
    const json& ij = at(file, lj, "inertia_about_com", w);
    const std::string wi = w + "inertia_about_com.";
    auto comp = [&](const char* k) { return number(file, at(file, ij, k, wi), wi + k); };
    l.inertia_about_com = {comp("xx"), comp("yy"), comp("zz"), comp("xy"), comp("xz"), comp("yz")};
    if (lj.contains("geometry")) {
      const json& gj = lj.at("geometry");
      const std::string wg = w + "geometry.";
      Geometry g;
      if (gj.is_object() && gj.contains("shape"))
        g.shape = text(file, gj.at("shape"), wg + "shape");
      g.radius = number(file, at(file, gj, "radius", wg), wg + "radius");
      g.length = number(file, at(file, gj, "length", wg), wg + "length");
      l.geometry = g;
    }
  }

  p.tool_tip_in_flange = vec3(file, at(file, j, "tool_tip_in_flange", ""), "tool_tip_in_flange");
  p.gravity = vec3(file, at(file, j, "gravity", ""), "gravity");
  const json& lim = at(file, j, "limits", "");
  constexpr double deg = std::numbers::pi / 180.0;
  p.limits.q_max =
      limits7(file, at(file, lim, "position_deg", "limits."), "limits.position_deg", deg);
  p.limits.qd_max =
      limits7(file, at(file, lim, "velocity_deg_s", "limits."), "limits.velocity_deg_s", deg);
  p.limits.tau_max = limits7(file, at(file, lim, "torque_nm", "limits."), "limits.torque_nm", 1.0);
  return p;
}

}  // namespace lwrctl::model_file
