#pragma once
// Fixed-size LU factorization with partial pivoting, P A = L U, and the explicit inverse,
// for the M x M block J_a of Ott's null-space basis (projection.hpp, M <= 6).
//
// Why not Eigen's PartialPivLU (issue 23): for these sizes its unblocked kernel works on a
// dynamically strided Ref, and PartialPivLU::rcond() solves four to five times; together
// they were a fifth of the cycle. Here the factor is plain loops, unrolled outright, with each
// pivot's reciprocal formed once. The basis needs J_a^-1 J_b and J_a^-1 (dJ/dt Z^T), by
// solves where J_b has few columns, and the 1-norm condition number of J_a against a
// threshold: there an upper bound of ||J_a^-1||_1 from the factor
// (inverse_norm1_upper_bound()) settles it in most cycles, and the exact value from the
// explicit inverse settles the rest (Eigen's estimate is a lower
// bound of ||J_a^-1||_1, so its rcond is never smaller than the exact one: the exact value
// falls back to the SVD basis no later).
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstddef>

namespace lwrctl::firmware {

template <int M>
struct PivotedLu {
  using Square = Eigen::Matrix<double, M, M>;
  Square lu = Square::Identity();  // unit lower L below the diagonal, U on and above
  std::array<int, static_cast<std::size_t>(M)> perm{};  // row i of P A is row perm[i] of A
  Eigen::Matrix<double, M, 1> inv_pivot = Eigen::Matrix<double, M, 1>::Ones();
  bool singular = false;  // a zero pivot (then the inverse is not formed)

  void compute(const Square& A) noexcept {
    lu = A;
    singular = false;
#pragma GCC unroll 8
    for (int i = 0; i < M; ++i) perm[static_cast<std::size_t>(i)] = i;
#pragma GCC unroll 8
    for (int k = 0; k < M; ++k) {
      int p = k;
      double best = std::abs(lu(k, k));
#pragma GCC unroll 8
      for (int i = k + 1; i < M; ++i) {
        const double a = std::abs(lu(i, k));
        if (a > best) {
          best = a;
          p = i;
        }
      }
      if (p != k) {
        lu.row(k).swap(lu.row(p));
        std::swap(perm[static_cast<std::size_t>(k)], perm[static_cast<std::size_t>(p)]);
      }
      if (!(best > 0.0)) {  // zero or NaN column: singular
        singular = true;
        inv_pivot(k) = 0.0;
        continue;
      }
      const double inv = 1.0 / lu(k, k);
      inv_pivot(k) = inv;
#pragma GCC unroll 8
      for (int i = k + 1; i < M; ++i) {
        const double l = lu(i, k) * inv;
        lu(i, k) = l;
#pragma GCC unroll 8
        for (int j = k + 1; j < M; ++j) lu(i, j) -= l * lu(k, j);
      }
    }
  }

  // A^-1 b (only when !singular): L U x = P b.
  [[nodiscard]] Eigen::Matrix<double, M, 1> solve(
      const Eigen::Matrix<double, M, 1>& b) const noexcept {
    Eigen::Matrix<double, M, 1> x;
#pragma GCC unroll 8
    for (int i = 0; i < M; ++i) x(i) = b(perm[static_cast<std::size_t>(i)]);
#pragma GCC unroll 8
    for (int i = 0; i < M; ++i)
#pragma GCC unroll 8
      for (int j = 0; j < i; ++j) x(i) -= lu(i, j) * x(j);
#pragma GCC unroll 8
    for (int i = M - 1; i >= 0; --i) {
#pragma GCC unroll 8
      for (int j = i + 1; j < M; ++j) x(i) -= lu(i, j) * x(j);
      x(i) *= inv_pivot(i);
    }
    return x;
  }
  // A^-T b (only when !singular): A^T = U^T L^T P, so U^T w = b (forward), L^T z = w
  // (backward, unit diagonal) and x = P^T z.
  [[nodiscard]] Eigen::Matrix<double, M, 1> solve_transposed(
      const Eigen::Matrix<double, M, 1>& b) const noexcept {
    Eigen::Matrix<double, M, 1> w;
#pragma GCC unroll 8
    for (int i = 0; i < M; ++i) {
      double v = b(i);
#pragma GCC unroll 8
      for (int j = 0; j < i; ++j) v -= lu(j, i) * w(j);
      w(i) = v * inv_pivot(i);
    }
#pragma GCC unroll 8
    for (int i = M - 1; i >= 0; --i)
#pragma GCC unroll 8
      for (int j = i + 1; j < M; ++j) w(i) -= lu(j, i) * w(j);
    Eigen::Matrix<double, M, 1> x;
#pragma GCC unroll 8
    for (int i = 0; i < M; ++i) x(perm[static_cast<std::size_t>(i)]) = w(i);
    return x;
  }
  template <int C>
  [[nodiscard]] Eigen::Matrix<double, M, C> solve(
      const Eigen::Matrix<double, M, C>& B) const noexcept requires(C != 1) {
    Eigen::Matrix<double, M, C> X;
#pragma GCC unroll 8
    for (int c = 0; c < C; ++c) X.col(c) = solve(Eigen::Matrix<double, M, 1>(B.col(c)));
    return X;
  }

  // An upper bound of ||A^-1||_1 from the factor alone, O(M^2) (only when !singular).
  // A^-1 = U^-1 L^-1 P, so ||A^-1||_1 <= ||U^-1||_1 ||L^-1||_1; for a triangular T,
  // |T^-1| <= M(T)^-1 entrywise with the comparison matrix M(T) (|t_ii| on the diagonal,
  // -|t_ij| off it; Higham, Accuracy and Stability of Numerical Algorithms, sec. 8.2), and
  // M(T)^-1 >= 0, so ||M(T)^-1||_1 is the largest entry of y with M(T)^T y = e: one
  // substitution per factor. Each step only adds non-negative terms, so the computed y is
  // at least the exact one to within the rounding of M^2 additions (relative M^2 eps,
  // covered by the caller's margin).
  [[nodiscard]] double inverse_norm1_upper_bound() const noexcept {
    Eigen::Matrix<double, M, 1> y;
    double u = 0.0;  // ||M(U)^-1||_1: M(U)^T is lower triangular
#pragma GCC unroll 8
    for (int j = 0; j < M; ++j) {
      double v = 1.0;
#pragma GCC unroll 8
      for (int i = 0; i < j; ++i) v += std::abs(lu(i, j)) * y(i);
      y(j) = v * std::abs(inv_pivot(j));
      u = y(j) > u ? y(j) : u;
    }
    double l = 0.0;  // ||M(L)^-1||_1: M(L)^T is unit upper triangular
#pragma GCC unroll 8
    for (int j = M - 1; j >= 0; --j) {
      double v = 1.0;
#pragma GCC unroll 8
      for (int i = j + 1; i < M; ++i) v += std::abs(lu(i, j)) * y(i);
      y(j) = v;
      l = v > l ? v : l;
    }
    return u * l;
  }

  // A^-1 (only when !singular): column c solves L U x = P e_c.
  void inverse(Square& X) const noexcept {
    for (int c = 0; c < M; ++c) {
      Eigen::Matrix<double, M, 1> x;
      for (int i = 0; i < M; ++i) x(i) = perm[static_cast<std::size_t>(i)] == c ? 1.0 : 0.0;
      for (int i = 0; i < M; ++i)
        for (int j = 0; j < i; ++j) x(i) -= lu(i, j) * x(j);
      for (int i = M - 1; i >= 0; --i) {
        for (int j = i + 1; j < M; ++j) x(i) -= lu(i, j) * x(j);
        x(i) *= inv_pivot(i);
      }
      X.col(c) = x;
    }
  }
};

// 1 / (||A||_1 ||A^-1||_1), the reciprocal condition number in the 1-norm (0 if singular).
template <int M>
[[nodiscard]] double reciprocal_condition(const Eigen::Matrix<double, M, M>& A,
                                          const Eigen::Matrix<double, M, M>& A_inverse) noexcept {
  const double a = A.cwiseAbs().colwise().sum().maxCoeff();
  const double b = A_inverse.cwiseAbs().colwise().sum().maxCoeff();
  const double d = a * b;
  return d > 0.0 ? 1.0 / d : 0.0;
}

}  // namespace lwrctl::firmware
