// Exact time derivatives through the generated templates: instantiating them with a
// forward-mode dual number (value, d/dt along qd) gives dM/dt and dJ/dt without any
// finite-difference error, so dM/dt = C + C^T (what the momentum observer, eq. 21, relies
// on) and the generated Jdot are checked to round-off.
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "dual_workspace.hpp"
#include "kdl_reference.hpp"
#include "lwr4_gen.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::test {
namespace {

TEST(ModelDual, InertiaDerivativeEqualsCPlusCTransposeAndJdotIsExact) {
  const KdlModel kdl = load_kdl_model(model_params_path());
  const model::Params params = model::nominal_params();
  StateSampler sampler(kdl, 777);
  model::Workspace ws;
  DualWorkspace dw;
  DArr<3, 1> grav;
  for (int i = 0; i < 3; ++i) grav(i) = Dual(params.gravity(i));
  double worst_skew = 0.0, worst_jdot = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const State s = sampler.next();
    for (int i = 0; i < 7; ++i) {
      const double q = s.q(i), qd = s.qd(i);
      dw.sin_q(i) = Dual(std::sin(q), std::cos(q) * qd);  // d/dt sin q = cos q qd
      dw.cos_q(i) = Dual(std::cos(q), -std::sin(q) * qd);
      dw.qd(i) = Dual(qd);
    }
    model::gen::dynamics<Dual>(dw, grav);
    model::update_dynamics(params, ws, s.q, s.qd);
    model::Mat7 mdot, mval;
    for (int r = 0; r < 7; ++r)
      for (int c = 0; c < 7; ++c) {
        mdot(r, c) = dw.M(r, c).d;
        mval(r, c) = dw.M(r, c).v;
      }
    ASSERT_LE((mval - ws.M).cwiseAbs().maxCoeff(), 1e-14);  // same values as the double build
    const double skew = (mdot - ws.C - ws.C.transpose()).cwiseAbs().maxCoeff() / std::max(1.0, mdot.norm());
    ASSERT_LE(skew, 1e-12) << "state " << n;

    for (model::Frame f : {model::Frame::kTool, model::Frame::kWrist}) {
      DArr<6, 7> J;
      DArr<3, 1> off;
      if (f == model::Frame::kTool) {
        for (int i = 0; i < 3; ++i) off(i) = Dual(params.tool_tip_in_flange(i));
        model::gen::point_jacobian_7<Dual>(dw, off, J);
      } else {
        model::gen::point_jacobian_5<Dual>(dw, off, J);
      }
      model::Mat67 jdot, jdot_exact;
      model::point_jacobian_dot(ws, f, model::Vec3::Zero(), jdot);
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 7; ++c) jdot_exact(r, c) = J(r, c).d;
      const double e = (jdot - jdot_exact).cwiseAbs().maxCoeff() / std::max(1.0, jdot_exact.norm());
      ASSERT_LE(e, 1e-12) << "state " << n;
      worst_jdot = std::max(worst_jdot, e);
    }
    worst_skew = std::max(worst_skew, skew);
  }
  RecordProperty("max_skew_error", std::to_string(worst_skew));
  RecordProperty("max_jdot_error", std::to_string(worst_jdot));
}

}  // namespace
}  // namespace lwrctl::test
