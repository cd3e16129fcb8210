#pragma once
// Fixed-size Cholesky factor A = L L^T of a symmetric positive definite N x N matrix, with
// the reciprocal of every pivot formed once (issue 23): a solve then costs multiplies
// only, which matters on the control boards, where a double division takes about 29
// cycles (docs/boards.md) and Eigen's LLT::solve divides by the diagonal in both
// triangular sweeps of every right-hand side.
//
// Plain scalar loops over compile-time bounds (fully unrolled for the small sizes of the
// projection chain); no heap, no exceptions. Only the lower triangle of A is read.
#include <Eigen/Core>
#include <cmath>

namespace lwrctl::firmware {

template <int N>
struct Cholesky {
  using Square = Eigen::Matrix<double, N, N>;
  using Vector = Eigen::Matrix<double, N, 1>;

  Square L = Square::Identity();      // lower triangle; the strict upper part is not used
  Vector inv_diag = Vector::Ones();   // 1 / L(k, k)
  double min_pivot = 1.0;             // smallest d_k = L(k, k)^2 before the floor (see compute)

  // Factors A. A pivot d_k <= floor (or NaN) is replaced by `floor` so that the factor stays
  // finite; min_pivot records the smallest unfloored pivot (<= lambda_min(A)), which the
  // damped least squares uses as its singularity measure (projection.hpp).
  void compute(const Square& A, double floor = 1e-300) noexcept {
    min_pivot = A(0, 0);
    for (int k = 0; k < N; ++k) {
      double d = A(k, k);
      for (int j = 0; j < k; ++j) d -= L(k, j) * L(k, j);
      if (k == 0 || d < min_pivot || std::isnan(d)) min_pivot = d;
      const double lkk = std::sqrt(d > floor ? d : floor);
      L(k, k) = lkk;
      const double inv = 1.0 / lkk;
      inv_diag(k) = inv;
      for (int i = k + 1; i < N; ++i) {
        double v = A(i, k);
        for (int j = 0; j < k; ++j) v -= L(i, j) * L(k, j);
        L(i, k) = v * inv;
      }
    }
  }

  // L^-1 b (forward substitution).
  template <class Rhs>
  void solve_lower_in_place(Rhs& b) const noexcept {
    for (int i = 0; i < N; ++i) {
      double v = b(i);
      for (int j = 0; j < i; ++j) v -= L(i, j) * b(j);
      b(i) = v * inv_diag(i);
    }
  }
  // L^-T b (back substitution).
  template <class Rhs>
  void solve_upper_in_place(Rhs& b) const noexcept {
    for (int i = N - 1; i >= 0; --i) {
      double v = b(i);
      for (int j = i + 1; j < N; ++j) v -= L(j, i) * b(j);
      b(i) = v * inv_diag(i);
    }
  }
  // A^-1 b.
  [[nodiscard]] Vector solve(const Vector& b) const noexcept {
    Vector x = b;
    solve_lower_in_place(x);
    solve_upper_in_place(x);
    return x;
  }
  // X = A^-1 B for a matrix right-hand side, one column at a time.
  template <int C>
  [[nodiscard]] Eigen::Matrix<double, N, C> solve(const Eigen::Matrix<double, N, C>& B) const noexcept
    requires(C != 1)
  {
    Eigen::Matrix<double, N, C> X = B;
    for (int c = 0; c < C; ++c) {
      auto col = X.col(c);
      solve_lower_in_place(col);
      solve_upper_in_place(col);
    }
    return X;
  }
  // A^-1, symmetric (diagnostics and the cold paths only).
  [[nodiscard]] Square inverse() const noexcept {
    Square X = solve(Square(Square::Identity()));
    return 0.5 * (X + X.transpose());
  }
  // The lower factor as a full matrix (zero above the diagonal).
  [[nodiscard]] Square matrixL() const noexcept { return L.template triangularView<Eigen::Lower>(); }
};

}  // namespace lwrctl::firmware
