#include "kdl_reference.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numbers>

#include <kdl/jntspaceinertiamatrix.hpp>
#include <kdl/rigidbodyinertia.hpp>
#include <kdl/rotationalinertia.hpp>
#include <kdl/segment.hpp>
#include <nlohmann/json.hpp>

namespace lwrctl::test {
namespace {

[[noreturn]] void fail(const std::string& msg) {
  std::fprintf(stderr, "kdl_reference: %s\n", msg.c_str());
  std::abort();
}

// The parameter file writes alpha as text ("pi/2", "-pi/2", "0") or as a number.
double parse_angle(const nlohmann::json& v) {
  if (v.is_number()) return v.get<double>();
  std::string s = v.get<std::string>();
  double sign = 1.0;
  if (!s.empty() && s[0] == '-') {
    sign = -1.0;
    s = s.substr(1);
  }
  if (s.rfind("pi", 0) == 0) {
    double value = std::numbers::pi;
    const std::string rest = s.substr(2);
    if (!rest.empty()) {
      if (rest[0] != '/') fail("cannot parse angle " + v.dump());
      value /= std::stod(rest.substr(1));
    }
    return sign * value;
  }
  return sign * std::stod(s);
}

}  // namespace

std::string model_params_path() { return LWRCTL_MODEL_PARAMS_PATH; }

KdlModel load_kdl_model(const std::string& json_path) {
  std::ifstream in(json_path);
  if (!in) fail("cannot open " + json_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  KdlModel m;
  const auto& dh = j.at("dh");
  const auto& links = j.at("links");
  for (std::size_t i = 0; i < 7; ++i) {
    const auto& row = dh.at(i);
    const auto& link = links.at(i);
    const auto& c = link.at("com");
    const auto& ic = link.at("inertia_about_com");
    // Inertia about the COM in DH frame i (the segment tip frame, as KDL expects);
    // RigidBodyInertia moves it to the segment frame origin itself.
    const KDL::RigidBodyInertia inertia(
        link.at("mass").get<double>(), KDL::Vector(c.at(0), c.at(1), c.at(2)),
        KDL::RotationalInertia(ic.at("xx"), ic.at("yy"), ic.at("zz"), ic.at("xy"), ic.at("xz"), ic.at("yz")));
    // KDL segment: Rz(q) * DH(a, alpha, d, theta) = Rz(q + theta) Tz(d) Tx(a) Rx(alpha).
    const KDL::Segment seg(link.at("name").get<std::string>(), KDL::Joint(KDL::Joint::RotZ),
                           KDL::Frame::DH(row.at("a").get<double>(), parse_angle(row.at("alpha")),
                                          row.at("d").get<double>(), row.value("theta_offset", 0.0)),
                           inertia);
    m.chain.addSegment(seg);
    if (i < 5) m.chain_wrist.addSegment(seg);
    m.chain_tool.addSegment(seg);
  }
  const auto& tool = j.at("tool_tip_in_flange");
  m.tool_tip_in_flange = model::Vec3(tool.at(0), tool.at(1), tool.at(2));
  m.chain_tool.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::None),
                                       KDL::Frame(KDL::Vector(tool.at(0), tool.at(1), tool.at(2)))));
  const auto& g = j.at("gravity");
  m.gravity = KDL::Vector(g.at(0), g.at(1), g.at(2));
  const auto& lim = j.at("limits");
  for (std::size_t i = 0; i < 7; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    m.q_max(k) = lim.at("position_deg").at(i).get<double>() * std::numbers::pi / 180.0;
    m.qd_max(k) = lim.at("velocity_deg_s").at(i).get<double>() * std::numbers::pi / 180.0;
  }
  return m;
}

State StateSampler::next() {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  State s;
  for (Eigen::Index i = 0; i < 7; ++i) s.q(i) = u(rng_) * q_max_(i);
  for (Eigen::Index i = 0; i < 7; ++i) s.qd(i) = u(rng_) * qd_max_(i);
  for (Eigen::Index i = 0; i < 7; ++i) s.qdd(i) = u(rng_) * qdd_range_;
  return s;
}

model::Mat7 to_eigen(const KDL::JntSpaceInertiaMatrix& m) {
  model::Mat7 out;
  for (unsigned r = 0; r < 7; ++r)
    for (unsigned c = 0; c < 7; ++c) out(r, c) = m(r, c);
  return out;
}

}  // namespace lwrctl::test
