#include "kdl_reference.hpp"

#include <cstdio>
#include <cstdlib>
#include <exception>

#include <kdl/jntspaceinertiamatrix.hpp>
#include <kdl/rigidbodyinertia.hpp>
#include <kdl/rotationalinertia.hpp>
#include <kdl/segment.hpp>

#include "lwrctl/model_file/params_file.hpp"

namespace lwrctl::test {

std::string model_params_path() { return model_file::default_params_path().string(); }

// The chains are built here on purpose, not shared with the control-cycle reference
// (bench/step/reference/src/robot.cpp builds its own from the same file): this is the
// independent reference the generated model is checked against, so it shares nothing
// with model/ but the parameter file and its reader (lwrctl_model_file).
KdlModel load_kdl_model(const std::string& json_path) {
  model_file::ParamsFile p;
  try {
    p = model_file::read_params_file(json_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kdl_reference: %s\n", e.what());
    std::abort();
  }
  KdlModel m;
  for (std::size_t i = 0; i < 7; ++i) {
    const model_file::DhRow& row = p.dh[i];
    const model_file::Link& link = p.links[i];
    const model_file::Inertia& ic = link.inertia_about_com;
    // Inertia about the COM in DH frame i (the segment tip frame, as KDL expects);
    // RigidBodyInertia moves it to the segment frame origin itself.
    const KDL::RigidBodyInertia inertia(
        link.mass, KDL::Vector(link.com[0], link.com[1], link.com[2]),
        KDL::RotationalInertia(ic.xx, ic.yy, ic.zz, ic.xy, ic.xz, ic.yz));
    // KDL segment: Rz(q) * DH(a, alpha, d, theta) = Rz(q + theta) Tz(d) Tx(a) Rx(alpha).
    const KDL::Segment seg(link.name, KDL::Joint(KDL::Joint::RotZ),
                           KDL::Frame::DH(row.a, row.alpha, row.d, row.theta_offset), inertia);
    m.chain.addSegment(seg);
    if (i < 5) m.chain_wrist.addSegment(seg);
    m.chain_tool.addSegment(seg);
  }
  const model_file::Vec3& tool = p.tool_tip_in_flange;
  m.tool_tip_in_flange = model::Vec3(tool[0], tool[1], tool[2]);
  m.chain_tool.addSegment(KDL::Segment("tool", KDL::Joint(KDL::Joint::None),
                                       KDL::Frame(KDL::Vector(tool[0], tool[1], tool[2]))));
  m.gravity = KDL::Vector(p.gravity[0], p.gravity[1], p.gravity[2]);
  for (std::size_t i = 0; i < 7; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    m.q_max(k) = p.limits.q_max[i];
    m.qd_max(k) = p.limits.qd_max[i];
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
