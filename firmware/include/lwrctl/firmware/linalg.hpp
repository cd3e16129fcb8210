#pragma once
// The heavy dense linear algebra of the controller, compiled once (firmware/src/linalg.cpp)
// instead of once per fixed matrix size and per task stack.
//
// Why: Eigen instantiates a whole decomposition (JacobiSVD with its QR preconditioners,
// SelfAdjointEigenSolver, the rcond estimator) for every distinct fixed size, and the
// projection chain of every stack has several sizes per level, so the header-only
// version compiled the same algorithms again and again (issue 7: about four fifths of a
// case file's compile time). These functions take any size up to the bounds below
// (square matrices as an Eigen::Map view, without a copy; row blocks as
// fixed-maximum-size matrices) and work on fixed-maximum-size matrices inside, so they never touch the heap.
//
// Only cold or start-up paths are compiled here (the SVD fallback of the null-space
// basis, the start() stability bound); the rcond estimate of the Ott basis, which runs
// every cycle, is a small template of scalar loops below.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>

namespace lwrctl::firmware::linalg {

inline constexpr int kMaxRows = 6;  // rows of an augmented Jacobian (n - 1 at most)
inline constexpr int kMaxSquare = 7;

// Up to 6 x 7 row blocks (augmented Jacobians, bases) and square views up to 7 x 7.
// Row blocks are passed as fixed-maximum-size copies: a 1 x 7 fixed-size matrix is row
// major in Eigen and could not be viewed without a (heap) copy; the copy is cheap and
// only on the cold path.
using Rows = Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::ColMajor, kMaxRows, 7>;
// A view, never an owner: a const Eigen::Ref<const MatrixXd> would carry a MatrixXd for
// the copy it may make, and with it malloc/free into the embedded library.
using SquareView = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
template <class Square>
[[nodiscard]] SquareView view(const Square& m) noexcept {
  return SquareView(m.data(), m.rows(), m.cols(), Eigen::OuterStride<>(m.outerStride()));
}

// Null-space basis by SVD (eq. 8, fallback of Ott's basis): J is m x 7 (1 <= m <= 6),
// Z the last 7 - m right singular vectors (rows, Z J^T = 0) and Zdot = -(J^+ Jdot Z^T)^T,
// the derivative of the basis transported without rotation inside the null space, with
// J^+ damped by 1e-12 on the squared singular values so that a rank-deficient J gives a
// finite result. Z and Zdot are (7 - m) x 7.
void svd_null_space_basis(const Rows& J, const Rows& Jdot, Rows& Z, Rows& Zdot) noexcept;

// Reciprocal condition number estimate in the 1-norm of the N x N matrix whose
// partial-pivoting LU factors are `lu` (unit lower L below the diagonal, U on and above,
// Eigen's PartialPivLU::matrixLU() layout) with row permutation `perm` (P A = L U,
// PartialPivLU::permutationP().indices()), and whose 1-norm is `l1_norm`: the same
// Hager-Higham estimator as Eigen's PartialPivLU::rcond() (1 for N = 1, 0 for a zero
// matrix). It runs every cycle on the Ott basis, so it is a template of plain scalar
// loops: cheap to instantiate (no expression templates) and fully unrolled.
template <int N, class Lu>
[[nodiscard]] double lu_rcond(const Lu& lu, const int* perm, double l1_norm) noexcept {
  using Vec = std::array<double, static_cast<std::size_t>(N)>;
  const auto at = [](Vec& v, int i) -> double& { return v[static_cast<std::size_t>(i)]; };
  // x = A^-1 b: permute, unit lower, upper (Eigen's PartialPivLU::solve).
  const auto solve = [&](const Vec& b, Vec& x) {
    for (int i = 0; i < N; ++i) at(x, perm[i]) = b[static_cast<std::size_t>(i)];
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < i; ++j) at(x, i) -= lu(i, j) * at(x, j);
    for (int i = N - 1; i >= 0; --i) {
      for (int j = i + 1; j < N; ++j) at(x, i) -= lu(i, j) * at(x, j);
      at(x, i) /= lu(i, i);
    }
  };
  // x = A^-T b: A^T = U^T L^T P.
  const auto solve_transposed = [&](const Vec& b, Vec& x) {
    Vec z = b;
    for (int i = 0; i < N; ++i) {
      for (int j = 0; j < i; ++j) at(z, i) -= lu(j, i) * at(z, j);
      at(z, i) /= lu(i, i);
    }
    for (int i = N - 1; i >= 0; --i)
      for (int j = i + 1; j < N; ++j) at(z, i) -= lu(j, i) * at(z, j);
    for (int i = 0; i < N; ++i) at(x, i) = at(z, perm[i]);
  };
  const auto l1 = [](const Vec& v) {
    double s = 0.0;
    for (double e : v) s += e < 0.0 ? -e : e;
    return s;
  };
  if (l1_norm == 0.0) return 0.0;
  if (N == 1) return 1.0;
  Vec v{};
  Vec b{};
  b.fill(1.0 / static_cast<double>(N));
  solve(b, v);
  double lower_bound = l1(v);
  double old_lower_bound = lower_bound;
  Vec sign{};
  Vec old_sign{};
  int v_max = -1;
  int old_v_max = -1;
  for (int it = 0; it < 4; ++it) {
    for (int i = 0; i < N; ++i) at(sign, i) = at(v, i) < 0.0 ? -1.0 : 1.0;
    if (it > 0 && sign == old_sign) break;
    solve_transposed(sign, v);
    v_max = 0;
    for (int i = 1; i < N; ++i) {
      const double a = at(v, i) < 0.0 ? -at(v, i) : at(v, i);
      const double m = at(v, v_max) < 0.0 ? -at(v, v_max) : at(v, v_max);
      if (a > m) v_max = i;
    }
    if (v_max == old_v_max) break;
    b.fill(0.0);
    at(b, v_max) = 1.0;
    solve(b, v);
    lower_bound = l1(v);
    if (lower_bound <= old_lower_bound) break;
    old_sign = sign;
    old_v_max = v_max;
    old_lower_bound = lower_bound;
  }
  double alternating_sign = 1.0;
  for (int i = 0; i < N; ++i) {
    at(b, i) = alternating_sign * (1.0 + static_cast<double>(i) / static_cast<double>(N - 1));
    alternating_sign = -alternating_sign;
  }
  solve(b, v);
  const double alternate_lower_bound = (2.0 * l1(v)) / (3.0 * static_cast<double>(N));
  const double inverse_norm =
      lower_bound > alternate_lower_bound ? lower_bound : alternate_lower_bound;
  return inverse_norm == 0.0 ? 0.0 : (1.0 / inverse_norm) / l1_norm;
}

// A mutable view of a square matrix (output of loop_gain_shaping).
using SquareOut = Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
template <class Square>
[[nodiscard]] SquareOut view_out(Square& m) noexcept {
  return SquareOut(m.data(), m.rows(), m.cols(), Eigen::OuterStride<>(m.outerStride()));
}

// Gain shaping of an explicit loop  Lambda nu_dot = S (-B nu + K x)  with an inertia
// floor (config.hpp, limits::kLoopDampingBound): `L` is the lower Cholesky factor of
// the n x n inertia Lambda = L L^T (1 <= n <= 7), `G` the symmetric positive
// semi-definite matrix of normalised gains (dt/b_max) B + (dt^2/k_max) K. With the
// generalised eigenpairs G v_i = gamma_i Lambda v_i (Lambda-orthonormal), the floored
// inertia Lambda_d has the eigenvalues max(1, gamma_i) in the same pencil, so
// Lambda_d >= Lambda and Lambda_d >= G, and
//   S = Lambda Lambda_d^-1 = L U diag(1 / max(1, gamma_i)) U^T L^-1,
// where U are the eigenvectors of L^-1 G L^-T. S = I when no mode is too light for its
// gains. The construction is invariant under a change of null-space basis (Lambda, B, K
// and G transform by congruence), so the torque stays basis independent. Returns the
// smallest factor 1 / max(1, gamma_i), in (0, 1].
[[nodiscard]] double loop_gain_shaping(const SquareView& L, const SquareView& G,
                                       SquareOut S) noexcept;

}  // namespace lwrctl::firmware::linalg
