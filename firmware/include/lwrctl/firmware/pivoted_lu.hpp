#pragma once
// Fixed-size LU factorization with partial pivoting, P A = L U, and the explicit inverse,
// for the M x M block J_a of Ott's null-space basis (projection.hpp, M <= 6).
//
// Why not Eigen's PartialPivLU (issue 23): for these sizes its unblocked kernel works on a
// dynamically strided Ref, and PartialPivLU::rcond() solves four to five times; together
// they were a fifth of the cycle. Here the factor is plain unrolled loops with each
// pivot's reciprocal formed once, and the inverse is formed outright: the basis needs
// J_a^-1 J_b and J_a^-1 (dJ/dt Z^T), i.e. products with it, and with it the 1-norm
// condition number is exact instead of estimated (Eigen's estimate is a lower bound of
// ||J_a^-1||_1, so its rcond is never smaller than the exact one: the exact value falls
// back to the SVD basis no later).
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
    for (int i = 0; i < M; ++i) perm[static_cast<std::size_t>(i)] = i;
    for (int k = 0; k < M; ++k) {
      int p = k;
      double best = std::abs(lu(k, k));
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
      for (int i = k + 1; i < M; ++i) {
        const double l = lu(i, k) * inv;
        lu(i, k) = l;
        for (int j = k + 1; j < M; ++j) lu(i, j) -= l * lu(k, j);
      }
    }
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
