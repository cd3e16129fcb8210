#pragma once
// The projection chain of section 3, with exact time derivatives:
//   null-space bases Z_i (eq. 8, Ott's analytic basis with an SVD fallback),
//   projected Jacobians Jbar_i (eq. 6) and their derivatives dJbar_i/dt,
//   augmented Jacobians (eq. 7), dynamically consistent inverses Jbar_i^# (eq. 11),
//   decoupled task inertias Lambda_i (eq. 4 with bars) with damped least squares.
//
// Inputs are M, dM/dt (= C + C^T) and the stacked task Jacobians J_i with dJ_i/dt;
// the derivatives are propagated analytically (forward mode) through every product
// and inverse of the chain, d(A^-1) = -A^-1 (dA/dt) A^-1, so dJbar_i/dt is exact for
// the current configuration and velocity (no differencing over the cycle).
//
// Free functions on a preallocated, fixed-size workspace; no heap.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <cmath>
#include <cstdint>
#include <tuple>
#include <type_traits>
#include <utility>

#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/linalg.hpp"
#include "lwrctl/firmware/task_stack.hpp"

namespace lwrctl::firmware {

enum class BasisMethod : std::uint8_t { kOtt, kSvd };

template <int R, int C>
using Mat = Eigen::Matrix<double, R, C>;

// X = A^-1 B for a factorization `dec` of A, one right-hand-side column at a time.
// Eigen's solve() with a matrix right-hand side goes through the blocked
// triangular_solve_matrix kernel, which references malloc/free for large sizes (never
// taken for these fixed sizes, but the symbol ends up in the embedded library); the
// vector kernel does not. Checked by scripts/check-embedded-symbols.sh.
template <class Dec, class Rhs, class Out>
void solve_columns(const Dec& dec, const Rhs& B, Out& X) noexcept {
  for (Eigen::Index j = 0; j < B.cols(); ++j) X.col(j) = dec.solve(B.col(j));
}

// ---------------------------------------------------------------------------
// Null-space basis of an m x 7 matrix J (eq. 8): Z (7-m x 7, full row rank) with
// J Z^T = 0, and a consistent time derivative Zdot (J Zdot^T + Jdot Z^T = 0).
//
// Ott (2008): with J_a = the m columns of `columns` and J_b the others,
//   Z = [-(J_a^-1 J_b)^T, I]   (in the a/b column order),
// smooth wherever J_a is invertible; its exact derivative is
//   Zdot^T = -[J_a^-1; 0] Jdot Z^T.
// SVD: Z = the last 7-m right singular vectors; Zdot^T = -J^+ Jdot Z^T is the
// derivative of the basis transported without rotation inside the null space.
// Every quantity downstream that reaches the torque depends only on the subspace
// (projectors T_i, Jbar_i, Jbar_r^T Z, ...), so either basis gives the same torque.
template <int M>
struct BasisWork {
  Mat<M, M> Ja;
  Mat<M, 7 - M> Jb;
  Mat<M, 7 - M> X;        // J_a^-1 J_b
  Mat<M, 7 - M> JdotZt;   // Jdot Z^T
  Eigen::PartialPivLU<Mat<M, M>> lu;
  double rcond = 0.0;
};

template <int M>
[[nodiscard]] BasisMethod null_space_basis(const Mat<M, 7>& J, const Mat<M, 7>& Jdot,
                                           std::uint8_t columns, double svd_rcond,
                                           BasisWork<M>& w, Mat<7 - M, 7>& Z,
                                           Mat<7 - M, 7>& Zdot) noexcept {
  static_assert(M >= 1 && M < 7, "null space must be non-trivial");
  constexpr int K = 7 - M;
  // Column split (fixed order: a columns ascending, then b columns ascending).
  std::array<int, 7> a{};
  std::array<int, 7> b{};
  int na = 0;
  int nb = 0;
  for (int j = 0; j < 7; ++j) {
    if ((columns >> j) & 1u) {
      if (na < M) a[static_cast<std::size_t>(na)] = j;
      ++na;
    } else {
      if (nb < K) b[static_cast<std::size_t>(nb)] = j;
      ++nb;
    }
  }
  if (na == M) {
    for (int c = 0; c < M; ++c) w.Ja.col(c) = J.col(a[static_cast<std::size_t>(c)]);
    for (int c = 0; c < K; ++c) w.Jb.col(c) = J.col(b[static_cast<std::size_t>(c)]);
    w.lu.compute(w.Ja);
    // Eigen's PartialPivLU::rcond() estimator, without its expression templates.
    w.rcond = linalg::lu_rcond<M>(w.lu.matrixLU(), w.lu.permutationP().indices().data(),
                               w.Ja.cwiseAbs().colwise().sum().maxCoeff());
  } else {
    w.rcond = 0.0;
  }
  if (w.rcond >= svd_rcond && std::isfinite(w.rcond)) {
    solve_columns(w.lu, w.Jb, w.X);
    Z.setZero();
    for (int k = 0; k < K; ++k) {
      for (int c = 0; c < M; ++c) Z(k, a[static_cast<std::size_t>(c)]) = -w.X(c, k);
      Z(k, b[static_cast<std::size_t>(k)]) = 1.0;
    }
    w.JdotZt.noalias() = Jdot * Z.transpose();
    Mat<M, K> dXa;  // rows of Zdot^T on the a columns
    solve_columns(w.lu, w.JdotZt, dXa);
    Zdot.setZero();
    for (int k = 0; k < K; ++k)
      for (int c = 0; c < M; ++c) Zdot(k, a[static_cast<std::size_t>(c)]) = -dXa(c, k);
    return BasisMethod::kOtt;
  }
  // Cold path: J_a ill-conditioned (or the partition does not fit), SVD basis.
  const linalg::Rows J_rows = J;
  const linalg::Rows Jdot_rows = Jdot;
  linalg::Rows Z_rows, Zdot_rows;
  linalg::svd_null_space_basis(J_rows, Jdot_rows, Z_rows, Zdot_rows);
  Z = Z_rows;
  Zdot = Zdot_rows;
  return BasisMethod::kSvd;
}

// ---------------------------------------------------------------------------
// Damped inverse of the SPD task matrix A = Jbar M^-1 Jbar^T (Remark 4). Returns the
// singularity measure s (smallest pivot of the unpivoted Cholesky factor, >= lambda_min(A))
// and writes Lambda = (A + delta^2 I)^-1 with delta^2 = max_damping (1 - (s/threshold)^2)
// for s < threshold, 0 otherwise.
template <int N>
struct DlsWork {
  Eigen::LLT<Mat<N, N>> llt;
  Mat<N, N> Ad;
};

template <int N>
double damped_task_inertia(const Mat<N, N>& A, const DlsConfig& cfg, DlsWork<N>& w,
                           Mat<N, N>& Lambda, bool& damped) noexcept {
  // Unpivoted Cholesky pivots: d_k = A_kk - sum_j L_kj^2 (computed explicitly so a
  // non-positive pivot is measured instead of aborting the factorization).
  Mat<N, N> L = Mat<N, N>::Zero();
  double s = A(0, 0);
  for (int k = 0; k < N; ++k) {
    double d = A(k, k);
    for (int j = 0; j < k; ++j) d -= L(k, j) * L(k, j);
    s = (k == 0 || d < s) ? d : s;
    const double lkk = std::sqrt(d > 1e-300 ? d : 1e-300);
    L(k, k) = lkk;
    for (int i = k + 1; i < N; ++i) {
      double v = A(i, k);
      for (int j = 0; j < k; ++j) v -= L(i, j) * L(k, j);
      L(i, k) = v / lkk;
    }
  }
  if (!(s >= 0.0)) s = 0.0;  // also catches NaN
  double delta2 = 0.0;
  if (s < cfg.threshold) {
    const double ratio = s / cfg.threshold;
    delta2 = cfg.max_damping * (1.0 - ratio * ratio);
  }
  damped = delta2 > 0.0;
  w.Ad = A;
  w.Ad.diagonal().array() += delta2;
  w.llt.compute(w.Ad);
  solve_columns(w.llt, Mat<N, N>::Identity(), Lambda);
  Lambda = 0.5 * (Lambda + Lambda.transpose()).eval();
  return s;
}

// ---------------------------------------------------------------------------
// Per-level workspace. N = n_i, Maug = rows of J_aug,i (levels 1..i).
template <int N, int Maug>
struct LevelWork {
  static constexpr int kDim = N;
  static constexpr int kAug = Maug;
  static constexpr int kNull = 7 - Maug;
  Mat<N, 7> J, Jdot;          // task Jacobian rows (unprojected) and dJ/dt
  Mat<N, 7> Jbar, Jbar_dot;   // eq. 6 and d/dt
  Mat<7, 7> T, T_dot;         // T_{i-1} = Z^T (Z M Z^T)^-1 Z M of the level above (I for i = 1)
  Mat<Maug, 7> Jaug, Jaug_dot;  // eq. 7
  Mat<kNull, 7> Z, Z_dot;       // eq. 8: J_aug,i Z_i^T = 0
  Mat<7, N> Minv_JbarT;         // M^-1 Jbar^T
  Mat<N, N> A;                  // Jbar M^-1 Jbar^T
  Mat<N, N> Lambda;             // Lambda_i (DLS), eq. 4 with bars
  Mat<7, N> Jbar_pinv;          // Jbar_i^# = M^-1 Jbar^T Lambda, eq. 11
  BasisWork<Maug> basis_work;
  DlsWork<N> dls_work;
  double singularity = 0.0;
  bool damped = false;
  BasisMethod basis = BasisMethod::kOtt;
};

// Null-space level r: Lambda_r = Z M Z^T (n_r x n_r), Jbar_r = Lambda_r^-1 Z M (eq. 6),
// Jbar_r^# = Z^T (eq. 11).
template <int Nr>
struct NullLevelWork {
  Mat<Nr, 7> Z, Z_dot;          // Z_{r-1} (copy of the last main level's basis)
  Mat<Nr, Nr> Lambda, Lambda_dot;
  Eigen::LLT<Mat<Nr, Nr>> Lambda_llt;
  Mat<Nr, 7> ZM;                // Z M
  Mat<Nr, 7> Jbar, Jbar_dot;    // eq. 6 (i = r) and d/dt
};

namespace detail {
template <class Stack, class Seq>
struct LevelTupleImpl;
template <class Stack, std::size_t... I>
struct LevelTupleImpl<Stack, std::index_sequence<I...>> {
  using type = std::tuple<LevelWork<Stack::kDims[I], Stack::aug_dim(static_cast<int>(I))>...>;
};
}  // namespace detail

template <class Stack>
struct Projection {
  using Levels = typename detail::LevelTupleImpl<
      Stack, std::make_index_sequence<static_cast<std::size_t>(Stack::kMainLevels)>>::type;
  Levels levels;
  NullLevelWork<Stack::kNullDim> null;
  Eigen::LLT<Mat7> M_llt;
  Mat7 M = Mat7::Identity();
  Mat7 M_dot = Mat7::Zero();

  template <int I>
  auto& level() noexcept {
    return std::get<static_cast<std::size_t>(I)>(levels);
  }
  template <int I>
  const auto& level() const noexcept {
    return std::get<static_cast<std::size_t>(I)>(levels);
  }
};

// Projection T = Z^T (Z M Z^T)^-1 Z M and its derivative, for the level below the
// basis (Z, Zdot). Also returns Y = (Z M Z^T)^-1 Z M (= Jbar_r for the last basis).
template <int K>
void projector(const Mat<K, 7>& Z, const Mat<K, 7>& Zdot, const Mat7& M, const Mat7& Mdot,
               Mat<K, K>& Lz, Mat<K, K>& Lz_dot, Eigen::LLT<Mat<K, K>>& llt, Mat<K, 7>& ZM,
               Mat<K, 7>& Y, Mat<K, 7>& Y_dot) noexcept {
  ZM.noalias() = Z * M;
  Lz.noalias() = ZM * Z.transpose();
  const Mat<K, 7> ZdotM = Zdot * M;
  const Mat<K, K> a = ZdotM * Z.transpose();
  Lz_dot.noalias() = Z * Mdot * Z.transpose();
  Lz_dot += a + a.transpose();
  llt.compute(Lz);
  solve_columns(llt, ZM, Y);
  // d/dt (Lz^-1 Z M) = Lz^-1 (Zdot M + Z Mdot - Lz_dot Lz^-1 Z M)
  Mat<K, 7> rhs = ZdotM;
  rhs.noalias() += Z * Mdot;
  rhs.noalias() -= Lz_dot * Y;
  solve_columns(llt, rhs, Y_dot);
}

// Runs the chain for all levels. Before the call, set p.M, p.M_dot and each level's J
// and Jdot. Each level records whether it was regular (LevelWork::damped, ::basis).
template <class Stack>
void project(const BasisConfig<Stack::kMainLevels>& basis_cfg, const DlsConfig& dls_cfg,
             Projection<Stack>& p) noexcept {
  p.M_llt.compute(p.M);
  for_each_level<Stack>([&](auto level) {
    constexpr int i = decltype(level)::value;
    auto& L = p.template level<i>();
    using LW = std::remove_reference_t<decltype(L)>;
    constexpr int N = LW::kDim;
    constexpr int Maug = LW::kAug;
    if constexpr (i == 0) {
      // eq. 6, i = 1: Jbar_1 = J_1
      L.T.setIdentity();
      L.T_dot.setZero();
      L.Jbar = L.J;
      L.Jbar_dot = L.Jdot;
      L.Jaug = L.Jbar;
      L.Jaug_dot = L.Jbar_dot;
    } else {
      auto& U = p.template level<i - 1>();
      constexpr int K = std::remove_reference_t<decltype(U)>::kNull;
      // eq. 6, 1 < i < r: Jbar_i = J_i T_{i-1}
      Mat<K, K> Lz, Lz_dot;
      Eigen::LLT<Mat<K, K>> llt;
      Mat<K, 7> ZM, Y, Y_dot;
      projector<K>(U.Z, U.Z_dot, p.M, p.M_dot, Lz, Lz_dot, llt, ZM, Y, Y_dot);
      L.T.noalias() = U.Z.transpose() * Y;
      L.T_dot.noalias() = U.Z_dot.transpose() * Y;
      L.T_dot.noalias() += U.Z.transpose() * Y_dot;
      L.Jbar.noalias() = L.J * L.T;
      L.Jbar_dot.noalias() = L.Jdot * L.T;
      L.Jbar_dot.noalias() += L.J * L.T_dot;
      // eq. 7
      L.Jaug.template topRows<Maug - N>() = U.Jaug;
      L.Jaug.template bottomRows<N>() = L.Jbar;
      L.Jaug_dot.template topRows<Maug - N>() = U.Jaug_dot;
      L.Jaug_dot.template bottomRows<N>() = L.Jbar_dot;
    }
    // eq. 8
    L.basis = null_space_basis<Maug>(L.Jaug, L.Jaug_dot,
                                     basis_cfg.ott_columns[static_cast<std::size_t>(i)],
                                     basis_cfg.svd_rcond, L.basis_work, L.Z, L.Z_dot);
    // eq. 4 (bars) and eq. 11
    solve_columns(p.M_llt, L.Jbar.transpose(), L.Minv_JbarT);
    L.A.noalias() = L.Jbar * L.Minv_JbarT;
    L.A = 0.5 * (L.A + L.A.transpose()).eval();
    L.singularity = damped_task_inertia<N>(L.A, dls_cfg, L.dls_work, L.Lambda, L.damped);
    L.Jbar_pinv.noalias() = L.Minv_JbarT * L.Lambda;
  });

  // Level r: eq. 6 (i = r) with Z_{r-1}; Lambda_r = Z M Z^T.
  auto& last = p.template level<Stack::kMainLevels - 1>();
  auto& n = p.null;
  n.Z = last.Z;
  n.Z_dot = last.Z_dot;
  projector<Stack::kNullDim>(n.Z, n.Z_dot, p.M, p.M_dot, n.Lambda, n.Lambda_dot, n.Lambda_llt,
                             n.ZM, n.Jbar, n.Jbar_dot);
}

}  // namespace lwrctl::firmware
