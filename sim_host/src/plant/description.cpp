#include "lwrctl/sim/description.hpp"

#include <cmath>
#include <stdexcept>

#include "lwrctl/model_file/params_file.hpp"

namespace lwrctl::sim {
namespace {

Vec3 to_eigen(const model_file::Vec3& v) { return Vec3(v[0], v[1], v[2]); }

Vec7 to_eigen(const model_file::Vec7& v) {
  Vec7 out;
  for (std::size_t i = 0; i < 7; ++i) out[static_cast<Eigen::Index>(i)] = v[i];
  return out;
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

std::filesystem::path source_dir() {
  return std::filesystem::path(LWRCTL_SOURCE_DIR).lexically_normal();
}
std::filesystem::path default_bus_file() {
  return source_dir() / "firmware" / "boards" / "linux" / "config" / "bus_two_fd.json";
}
std::filesystem::path default_description_path() { return source_dir() / "model" / "lwr4.json"; }

RobotDescription load_description(const std::filesystem::path& file) {
  const model_file::ParamsFile p = model_file::read_params_file(file);
  RobotDescription d;
  for (std::size_t i = 0; i < 7; ++i) {
    d.dh[i] = {p.dh[i].a, p.dh[i].alpha, p.dh[i].d, p.dh[i].theta_offset};
    const model_file::Link& pl = p.links[i];
    LinkDescription& l = d.links[i];
    l.name = pl.name;
    l.mass = pl.mass;
    l.com = to_eigen(pl.com);
    const model_file::Inertia& I = pl.inertia_about_com;
    l.inertia_about_com << I.xx, I.xy, I.xz, I.xy, I.yy, I.yz, I.xz, I.yz, I.zz;
    // The collision cylinders: optional in the file format, required here.
    if (!pl.geometry)
      throw std::runtime_error(file.string() + ": field 'links[" + std::to_string(i) +
                               "].geometry': missing");
    l.radius = pl.geometry->radius;
    l.length = pl.geometry->length;
  }
  d.tool_tip_in_flange = to_eigen(p.tool_tip_in_flange);
  d.gravity = to_eigen(p.gravity);
  d.q_max = to_eigen(p.limits.q_max);
  d.q_min = -d.q_max;
  d.qd_max = to_eigen(p.limits.qd_max);
  d.tau_max = to_eigen(p.limits.tau_max);
  return d;
}

std::array<Mat4, kJoints + 1> dh_forward(const RobotDescription& d, const Vec7& q) {
  std::array<Mat4, kJoints + 1> t;
  t[0].setIdentity();
  for (std::size_t i = 0; i < 7; ++i)
    t[i + 1] = t[i] * dh_transform(d.dh[i], q[static_cast<Eigen::Index>(i)]);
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
