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
// Compiled here: the SVD fallback of the null-space basis (cold) and the gain shaping of
// the null-space loop (every cycle; closed form for n <= 2).
#include <Eigen/Core>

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
