// Zero heap allocations in every model call: a counting global operator new (whole process,
// including the facade compiled in lwrctl_model) and Eigen's own EIGEN_RUNTIME_NO_MALLOC
// assertion (this translation unit, where the generated templates are instantiated too).
#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "compile this test with EIGEN_RUNTIME_NO_MALLOC"
#endif
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "lwr4_gen.hpp"
#include "lwrctl/model/gen_state.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::test {
namespace {

using model::Frame;

TEST(ModelAlloc, EveryCallIsHeapFree) {
  const model::Params params = model::nominal_params();
  model::Workspace ws;
  model::Vec7 q, qd, qdd, tau;
  q << 0.1, 0.5, -0.3, -1.2, 0.7, 0.9, -0.4;
  qd << 0.5, -0.2, 0.3, 0.8, -1.0, 0.4, 1.5;
  qdd << 1, 2, 3, -1, -2, -3, 0.5;
  model::Mat67 J, Jdot;
  model::Vec6 b;
  const model::Vec3 offset(0.01, -0.02, 0.03);

  AllocationScope scope;
  Eigen::internal::set_is_malloc_allowed(false);
  model::update_kinematics(params, ws, q);
  model::update_dynamics(params, ws, q, qd);
  for (std::uint8_t f = 0; f < model::kNumFrames; ++f) {
    model::point_jacobian(ws, static_cast<Frame>(f), offset, J);
    model::point_jacobian_dot(ws, static_cast<Frame>(f), offset, Jdot);
    model::point_jacobian_dot_qd(ws, static_cast<Frame>(f), offset, b);
    (void)model::point_position(ws, static_cast<Frame>(f), offset);
  }
  {
    model::Mat67 Jw, Jdw;
    model::task_point_jacobians(ws, J, Jdot, Jw, Jdw);
  }
  model::inverse_dynamics(params, ws, q, qd, qdd, tau);
  // The generated templates instantiated here, under Eigen's no-malloc assertion.
  model::GenState st = model::gen_state(ws);
  model::gen::kinematics<double>(st);
  model::gen::dynamics<double>(st, params.gravity);
  model::gen::rnea<double>(st, qdd, params.gravity, tau);
  model::gen::point_jacobian_7<double>(st, offset, J);
  model::gen::point_jacobian_dot_7<double>(st, offset, Jdot);
  model::gen::point_jacobian_dot_qd_5<double>(st, offset, b);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(scope.allocations(), 0u);
  // The calls did real work (guards against an optimised-away or empty call).
  EXPECT_GT(ws.M(0, 0), 0.0);
  EXPECT_NE(tau.norm(), 0.0);
}

TEST(ModelAlloc, CounterSeesAnAllocation) {
  AllocationScope scope;
  auto* p = new int(3);
  EXPECT_EQ(*p, 3);
  delete p;
  EXPECT_GE(scope.allocations(), 1u);
}

}  // namespace
}  // namespace lwrctl::test
