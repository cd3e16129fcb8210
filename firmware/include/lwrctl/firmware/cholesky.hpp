#pragma once
// Fixed-size, root-free Cholesky factor A = U P U^T of a symmetric positive definite N x N
// matrix (U unit lower triangular, P = diag(pivots): the LDL^T form of A = L L^T with
// L = U P^1/2), with the reciprocal of every pivot formed once (issue 23). Why:
//  - a solve is then two unit-triangular substitutions and one scaling, multiplies only;
//    on the control boards a double division or square root takes about 29 extra cycles
//    (docs/boards.md), and Eigen's LLT divides by the diagonal in both sweeps of every
//    right-hand side and takes N square roots per factorization;
//  - the substitutions are Eigen's own (vectorized, unrolled for fixed sizes), on the
//    vector kernel only: a matrix right-hand side is solved column by column, because
//    the blocked matrix kernel references malloc (scripts/check-embedded-symbols.sh);
//  - the pivots are the damped least squares' singularity measure (projection.hpp).
// No heap, no exceptions. Only the lower triangle of A is read.
#include <Eigen/Core>
#include <cmath>

namespace lwrctl::firmware {

template <int N>
struct Cholesky {
  using Square = Eigen::Matrix<double, N, N>;
  using Vector = Eigen::Matrix<double, N, 1>;

  Square U = Square::Identity();      // unit lower triangle (the strict upper part is unused)
  Vector inv_pivot = Vector::Ones();  // 1 / p_k
  double min_pivot = 1.0;             // smallest p_k before the floor (<= lambda_min(A))

  // Factors A. A pivot p_k <= floor (or NaN) is replaced by `floor`, so that the factor
  // stays finite; min_pivot records the smallest unfloored pivot (NaN if one was NaN).
  // The loops are unrolled outright (N <= 7): their bounds depend on k, which the compiler
  // does not unroll by itself, and the loop control was half the instructions (issue 23).
  void compute(const Square& A, double floor = 1e-300) noexcept {
    Vector pivot;
#pragma GCC unroll 8
    for (int k = 0; k < N; ++k) {
      // w_j = U_kj p_j for j < k: the row of U P used by the column below and the pivot.
      Vector w;
      double p = A(k, k);
#pragma GCC unroll 8
      for (int j = 0; j < k; ++j) {
        w(j) = U(k, j) * pivot(j);
        p -= U(k, j) * w(j);
      }
      if (k == 0 || p < min_pivot || std::isnan(p)) min_pivot = p;
      if (!(p > floor)) p = floor;
      pivot(k) = p;
      const double inv = 1.0 / p;
      inv_pivot(k) = inv;
#pragma GCC unroll 8
      for (int i = k + 1; i < N; ++i) {
        double v = A(i, k);
#pragma GCC unroll 8
        for (int j = 0; j < k; ++j) v -= U(i, j) * w(j);
        U(i, k) = v * inv;
      }
    }
  }

  // U^-1 b (unit lower substitution).
  template <class Rhs>
  void solve_unit_lower_in_place(Rhs&& b) const noexcept {
    U.template triangularView<Eigen::UnitLower>().solveInPlace(b);
  }
  // A^-1 b = U^-T P^-1 U^-1 b.
  [[nodiscard]] Vector solve(const Vector& b) const noexcept {
    Vector x = b;
    U.template triangularView<Eigen::UnitLower>().solveInPlace(x);
    x.array() *= inv_pivot.array();
    U.transpose().template triangularView<Eigen::UnitUpper>().solveInPlace(x);
    return x;
  }
  // X = A^-1 B for a matrix right-hand side, one column at a time (see above).
  template <int C>
  [[nodiscard]] Eigen::Matrix<double, N, C> solve(
      const Eigen::Matrix<double, N, C>& B) const noexcept requires(C != 1) {
    Eigen::Matrix<double, N, C> X;
    for (int c = 0; c < C; ++c) X.col(c) = solve(Vector(B.col(c)));
    return X;
  }
  // A^-1, symmetric (diagnostics and the cold paths only).
  [[nodiscard]] Square inverse() const noexcept {
    Square X;
    for (int c = 0; c < N; ++c) X.col(c) = solve(Vector(Vector::Unit(c)));
    return 0.5 * (X + X.transpose());
  }
  // The lower Cholesky factor L = U P^1/2 of A = L L^T (zero above the diagonal).
  [[nodiscard]] Square matrixL() const noexcept {
    Square L = U.template triangularView<Eigen::UnitLower>();
    for (int k = 0; k < N; ++k) L.col(k) *= std::sqrt(1.0 / inv_pivot(k));
    return L;
  }
};

}  // namespace lwrctl::firmware
