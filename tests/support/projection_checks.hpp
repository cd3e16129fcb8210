#pragma once
// The matrices of the projection chain that the cycle never forms (issue 23: projection.hpp
// keeps only what the torque law needs), rebuilt from the chain's own results so that the
// tests can check the paper's identities on them: T_{i-1} (eq. 6), Jbar_i^# (eq. 11),
// dJbar_i/dt and dJ_aug,i/dt (from the chain's products with vectors, applied to the unit
// vectors), and for level r dJbar_r/dt and dLambda_r/dt written out from Z, Zdot, M, dM/dt.
#include "lwrctl/firmware/projection.hpp"

namespace lwrctl::test {

using firmware::Mat;
using firmware::Mat7;
using firmware::Vec7;

// T_{i-1} = Z^T (Z M Z^T)^-1 Z M (I for the first level).
template <int I, class Stack>
Mat7 projector_matrix(const firmware::Projection<Stack>& p) {
  if constexpr (I == 0) {
    return Mat7::Identity();
  } else {
    const auto& L = p.template level<I>();
    const auto& U = p.template level<I - 1>();
    return U.Z.transpose() * L.above.Lz_factor.solve(L.above.ZM);
  }
}

// Jbar_i^# = M^-1 Jbar_i^T Lambda_i (eq. 11).
template <int I, class Stack>
auto jbar_pinv(const firmware::Projection<Stack>& p) {
  const auto& L = p.template level<I>();
  return (p.M.inverse() * L.Jbar.transpose() * firmware::task_inertia(L)).eval();
}

// dJbar_i/dt, column j = dJbar_i/dt e_j.
template <int I, class Stack>
auto jbar_dot(const firmware::Projection<Stack>& p) {
  const auto& L = p.template level<I>();
  using LW = std::remove_cvref_t<decltype(L)>;
  Mat<LW::kDim, 7> out;
  for (int j = 0; j < 7; ++j) {
    const Vec7 e = Vec7::Unit(j);
    out.col(j) = firmware::jbar_dot_times<I>(p, e, Vec7(p.M * e));
  }
  return out;
}

// dJ_aug,i/dt (eq. 7 differentiated).
template <int I, class Stack>
auto jaug_dot(const firmware::Projection<Stack>& p) {
  return firmware::jaug_dot_times<I>(p, Mat7(Mat7::Identity()), false);
}

// Level r: Lambda_r = Z M Z^T, its derivative, and dJbar_r/dt of Jbar_r = Lambda_r^-1 Z M.
template <class Stack>
auto null_lambda_dot(const firmware::Projection<Stack>& p) {
  const auto& n = p.null;
  const auto a = (n.Z_dot * p.M * n.Z.transpose()).eval();
  return (n.Z * p.M_dot * n.Z.transpose() + a + a.transpose()).eval();
}
template <class Stack>
auto null_jbar_dot(const firmware::Projection<Stack>& p) {
  const auto& n = p.null;
  const auto rhs =
      (n.Z_dot * p.M + n.Z * p.M_dot - null_lambda_dot(p) * firmware::null_space_jbar(n)).eval();
  return n.proj.Lz_factor.solve(rhs);
}

}  // namespace lwrctl::test
