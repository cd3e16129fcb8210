#pragma once
// The facade's side of the generated-code boundary (docs/model.md, "Generated code"). The
// generated functions (model/gen/lwr4_gen.hpp) read and write only their own state type,
// gen::State<S, P>; gen_state() binds a Workspace's fields to it by reference, so the generated
// code writes the workspace in place and the cycle copies nothing. This is the one place that
// pairs Workspace fields with generated members: renaming a Workspace field changes
// gen_state() here, never the generator or model/gen/.
//
// Not part of lwrctl_model's public interface: model/src uses it, and so does code that calls
// the generated templates on a Workspace itself (it links lwrctl_model_gen).
#include <array>
#include <type_traits>

#include "lwr4_gen.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::model {

// Container policy of gen::State: references to the workspace's Eigen storage; const ones when
// the workspace is const (the point functions and rnea only read).
template <bool kConst>
struct WorkspaceRefs {
  template <typename T>
  using Ref = std::conditional_t<kConst, const T&, T&>;
  using Vec7 = Ref<model::Vec7>;
  using Mat7 = Ref<model::Mat7>;
  // All kNumFrames poses: the generated code writes and reads entries 0..6 (DH frames 1..7)
  // through Pose::R and Pose::p; the facade owns the tool frame (entry 7).
  using Frames = Ref<std::array<Pose, kNumFrames>>;
  using Vec3s = Ref<std::array<Vec3, kNumJoints>>;
};

using GenState = gen::State<double, WorkspaceRefs<false>>;
using ConstGenState = gen::State<double, WorkspaceRefs<true>>;

// Designated initializers: a member the generator adds, drops or reorders is a compile error
// here rather than a silent mismatch (several members share a type).
[[nodiscard]] inline GenState gen_state(Workspace& ws) noexcept {
  return {.sin_q = ws.sin_q,
          .cos_q = ws.cos_q,
          .qd = ws.qd,
          .frame = ws.frame,
          .omega = ws.omega,
          .vel = ws.vel,
          .M = ws.M,
          .C = ws.C,
          .g = ws.g};
}

[[nodiscard]] inline ConstGenState gen_state(const Workspace& ws) noexcept {
  return {.sin_q = ws.sin_q,
          .cos_q = ws.cos_q,
          .qd = ws.qd,
          .frame = ws.frame,
          .omega = ws.omega,
          .vel = ws.vel,
          .M = ws.M,
          .C = ws.C,
          .g = ws.g};
}

}  // namespace lwrctl::model
