#pragma once
// The projection chain of section 3, with exact time derivatives:
//   null-space bases Z_i (eq. 8, Ott's analytic basis with an SVD fallback),
//   projected Jacobians Jbar_i (eq. 6) and their derivatives dJbar_i/dt,
//   augmented Jacobians (eq. 7), dynamically consistent inverses Jbar_i^# (eq. 11),
//   decoupled task inertias Lambda_i (eq. 4 with bars) with damped least squares.
//
// Inputs are M, dM/dt (= C + C^T), qd and the stacked task Jacobians J_i with dJ_i/dt;
// the derivatives are propagated analytically (forward mode) through every product
// and inverse of the chain, d(A^-1) = -A^-1 (dA/dt) A^-1, so dJbar_i/dt is exact for
// the current configuration and velocity (no differencing over the cycle).
//
// What the cycle forms (issue 23, docs/performance.md "The floor"): only what the torque
// law needs. The projector T_{i-1} = Z^T (Z M Z^T)^-1 Z M and its derivative are never
// formed as 7 x 7 matrices; with W = J_i Z^T and Lz = Z M Z^T,
//   Jbar_i = (W Lz^-1) (Z M)              (eq. 6)
//   Jbar_i M^-1 Jbar_i^T = W Lz^-1 W^T    (T M^-1 T^T = Z^T Lz^-1 Z: no solve with M)
// and dJbar_i/dt enters only as a product with a vector: dJbar_i/dt qd (the bias of
// eq. 19) and dJ_aug,i/dt Z_i^T (the basis derivative of the next level), by
// jbar_dot_times(). Every solve with M, Lz or Lambda_i uses one Cholesky factor per
// matrix and cycle, with its pivots' reciprocals (cholesky.hpp).
//
// Free functions on a preallocated, fixed-size workspace; no heap.
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <tuple>
#include <type_traits>
#include <utility>

#include "lwrctl/firmware/cholesky.hpp"
#include "lwrctl/firmware/config.hpp"
#include "lwrctl/firmware/linalg.hpp"
#include "lwrctl/firmware/pivoted_lu.hpp"
#include "lwrctl/firmware/task_stack.hpp"

namespace lwrctl::firmware {

enum class BasisMethod : std::uint8_t { kOtt, kSvd };

template <int R, int C>
using Mat = Eigen::Matrix<double, R, C>;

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
  Mat<M, M> Ja_inverse;  // formed when K > (M + 1) / 2, or the rcond bound does not settle it
  Mat<M, 7 - M> Jb;
  Mat<M, 7 - M> X;       // J_a^-1 J_b
  Mat<M, 7 - M> JdotZt;  // Jdot Z^T
  PivotedLu<M> lu;
  double rcond = 0.0;  // 1-norm reciprocal condition number of J_a, or a lower bound of it
  // Ott's basis: Z(k, b[k]) = 1 and zero on the other b columns, so Z^T c restricted to the
  // b columns is c (projected_velocity_in_range()). Valid when the last call chose kOtt.
  std::array<int, 7> b_cols{};
  std::array<int, 7> a_cols{};  // the a columns: Z(k, a[c]) = -X(c, k) (kOtt only)
  bool zdot_formed = true;      // false: Zdot left to null_space_zdot_times() (kOtt only)
};

// `jdot_times(V)` returns Jdot V for a 7 x c matrix V: the chain never forms the
// derivative of an augmented Jacobian below the first level (jbar_dot_times()), so the
// basis asks for the one product it needs, Jdot Z^T (and, on the cold SVD path, Jdot).
// form_zdot = false (Ott's basis only): Zdot is left unformed (zero) and
// BasisWork::zdot_formed false; the chain then applies Zdot to a vector on demand
// (null_space_zdot_times()), which is cheaper where only that product is needed. The SVD
// basis always forms Zdot.
template <int M, class JdotTimes>
[[nodiscard]] BasisMethod null_space_basis(const Mat<M, 7>& J, const JdotTimes& jdot_times,
                                           std::uint8_t columns, double svd_rcond, BasisWork<M>& w,
                                           Mat<7 - M, 7>& Z, Mat<7 - M, 7>& Zdot,
                                           bool form_zdot = true) noexcept {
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
  // The basis needs J_a^-1 times 2 K columns (J_b, dJ/dt Z^T): with K small against M
  // (the lower levels) by 2 K solves, and the inverse is formed only if the bound below does
  // not settle the basis; otherwise (the first level, K > M) the inverse, M solves, and
  // products with it are the cheaper way, and they give the exact rcond outright.
  constexpr bool kBySolves = 2 * K <= M + 1;
  bool ott = false;
  w.rcond = 0.0;
  if (na == M) {
    for (int c = 0; c < M; ++c) w.Ja.col(c) = J.col(a[static_cast<std::size_t>(c)]);
    for (int c = 0; c < K; ++c) w.Jb.col(c) = J.col(b[static_cast<std::size_t>(c)]);
    w.lu.compute(w.Ja);
    if (!w.lu.singular) {
      // rcond = 1 / (||J_a||_1 ||J_a^-1||_1) >= svd_rcond decides the basis. By solves:
      // first with the upper bound of ||J_a^-1||_1 (pivoted_lu.hpp), widened by 1e-10
      // relative for the rounding of both computations: when the lower bound of rcond it
      // gives passes, the exact rcond passes too, and the inverse is not formed (w.rcond then
      // holds that lower bound). Otherwise the exact rcond from the inverse decides.
      if constexpr (kBySolves) {
        const double a_norm = w.Ja.cwiseAbs().colwise().sum().maxCoeff();
        const double d = a_norm * w.lu.inverse_norm1_upper_bound() * (1.0 + 1e-10);
        w.rcond = d > 0.0 ? 1.0 / d : 0.0;
      }
      if (!kBySolves || !(w.rcond >= svd_rcond && std::isfinite(w.rcond))) {
        w.lu.inverse(w.Ja_inverse);
        w.rcond = reciprocal_condition<M>(w.Ja, w.Ja_inverse);
      }
      ott = w.rcond >= svd_rcond && std::isfinite(w.rcond);
    }
  }
  // J_a^-1 B, by the route chosen above.
  const auto ja_solve = [&](const Mat<M, K>& B) -> Mat<M, K> {
    if constexpr (kBySolves) {
      return w.lu.solve(B);
    } else {
      return w.Ja_inverse * B;
    }
  };
  if (ott) {
    w.b_cols = b;
    w.a_cols = a;
    w.X = ja_solve(w.Jb);
    Z.setZero();
    for (int k = 0; k < K; ++k) {
      for (int c = 0; c < M; ++c) Z(k, a[static_cast<std::size_t>(c)]) = -w.X(c, k);
      Z(k, b[static_cast<std::size_t>(k)]) = 1.0;
    }
    Zdot.setZero();
    w.zdot_formed = form_zdot;
    if (!form_zdot) return BasisMethod::kOtt;
    w.JdotZt = jdot_times(Mat<7, K>(Z.transpose()));
    const Mat<M, K> dXa = ja_solve(w.JdotZt);  // rows of Zdot^T on the a columns
    for (int k = 0; k < K; ++k)
      for (int c = 0; c < M; ++c) Zdot(k, a[static_cast<std::size_t>(c)]) = -dXa(c, k);
    return BasisMethod::kOtt;
  }
  // Cold path: J_a ill-conditioned (or the partition does not fit), SVD basis.
  const Mat<M, 7> Jdot = jdot_times(Mat7(Mat7::Identity()));
  const linalg::Rows J_rows = J;
  const linalg::Rows Jdot_rows = Jdot;
  linalg::Rows Z_rows, Zdot_rows;
  linalg::svd_null_space_basis(J_rows, Jdot_rows, Z_rows, Zdot_rows);
  Z = Z_rows;
  Zdot = Zdot_rows;
  w.zdot_formed = true;
  return BasisMethod::kSvd;
}

// ---------------------------------------------------------------------------
// Damped factor of the SPD task matrix A = Jbar M^-1 Jbar^T (Remark 4). Returns the
// singularity measure s (smallest pivot of the unpivoted Cholesky factor, >= lambda_min(A))
// and factors Lambda^-1 = A + delta^2 I with delta^2 = max_damping (1 - (s/threshold)^2)
// for s < threshold, 0 otherwise (undamped, the factor of A itself is kept).
template <int N>
double damped_task_factor(const Mat<N, N>& A, const DlsConfig& cfg, Cholesky<N>& factor,
                          bool& damped) noexcept {
  factor.compute(A);
  double s = factor.min_pivot;
  if (!(s >= 0.0)) s = 0.0;  // also catches NaN
  double delta2 = 0.0;
  if (s < cfg.threshold) {
    const double ratio = s / cfg.threshold;
    delta2 = cfg.max_damping * (1.0 - ratio * ratio);
  }
  damped = delta2 > 0.0;
  if (damped) {
    Mat<N, N> Ad = A;
    Ad.diagonal().array() += delta2;
    factor.compute(Ad);
  }
  return s;
}

// ---------------------------------------------------------------------------
// The projector of a basis Z (K x 7) onto the level below it: Z M and Lz = Z M Z^T with
// its factor. T = Z^T Lz^-1 Z M itself is never formed (see the file comment).
template <int K>
struct ProjectorWork {
  Mat<K, 7> ZM = Mat<K, 7>::Zero();      // Z M; its transpose is M Z^T (M is symmetric)
  Mat<K, K> Lz = Mat<K, K>::Identity();  // Z M Z^T
  Cholesky<K> Lz_factor;
};

template <int K>
void projector(const Mat<K, 7>& Z, const Mat7& M, ProjectorWork<K>& w) noexcept {
  w.ZM.noalias() = Z * M;
  for (int r = 0; r < K; ++r)  // symmetric: the lower triangle, mirrored
    for (int c = 0; c <= r; ++c) {
      const double v = w.ZM.row(r).dot(Z.row(c));
      w.Lz(r, c) = v;
      w.Lz(c, r) = v;
    }
  w.Lz_factor.compute(w.Lz);
}

// The same for Ott's basis (eq. 8), from its structure: row k of Z is e_{b_k}^T minus
// X(:, k) on the a columns, so (Z M)_k = M_{b_k} - sum_c X(c, k) M_{a_c} (rows of the
// symmetric M, read as its contiguous columns) and Lz(r, c) = (Z M)(r, b_c) -
// sum_m X(m, c) (Z M)(r, a_m): K x (7 - K) x 7 and K (K + 1) / 2 x (8 - K) multiply-adds
// instead of the dense K x 7 x 7 and K (K + 1) / 2 x 7 (issue 23; Case I: 84 + 40 instead of
// 196 + 70 for the first projector).
template <int K, int Ma>
void projector(const BasisWork<Ma>& ott, const Mat7& M, ProjectorWork<K>& w) noexcept {
  static_assert(K == 7 - Ma, "the basis of a Ma-row Jacobian has 7 - Ma rows");
  for (int k = 0; k < K; ++k) {
    Vec7 row = M.col(ott.b_cols[static_cast<std::size_t>(k)]);
    for (int c = 0; c < Ma; ++c)
      row.noalias() -= ott.X(c, k) * M.col(ott.a_cols[static_cast<std::size_t>(c)]);
    w.ZM.row(k) = row.transpose();
  }
  for (int r = 0; r < K; ++r)
    for (int c = 0; c <= r; ++c) {
      double v = w.ZM(r, ott.b_cols[static_cast<std::size_t>(c)]);
      for (int m = 0; m < Ma; ++m)
        v -= ott.X(m, c) * w.ZM(r, ott.a_cols[static_cast<std::size_t>(m)]);
      w.Lz(r, c) = v;
      w.Lz(c, r) = v;
    }
  w.Lz_factor.compute(w.Lz);
}

// T v and dT/dt v for the projector T = Z^T Lz^-1 Z M of (Z, Zdot), with m = M v given:
//   y = Lz^-1 Z m,  T v = Z^T y,  and with w = v - T v and s = Zdot^T y,
//   dT/dt v = s + Z^T Lz^-1 (Zdot M w + Z Mdot w - Z M s),
// from dT/dt = Zdot^T Lz^-1 Z M + Z^T Lz^-1 (Zdot M + Z Mdot - Lz_dot Lz^-1 Z M) with
// Lz_dot = Zdot M Z^T + Z Mdot Z^T + Z M Zdot^T. M T v = (Z M)^T y, so the product with
// Mdot is the only 7 x 7 one.
template <int K>
void projected_velocity(const Mat<K, 7>& Z, const Mat<K, 7>& Zdot, const ProjectorWork<K>& w,
                        const Mat7& Mdot, const Vec7& v, const Vec7& m, Vec7& Tv,
                        Vec7& Tdot_v) noexcept {
  const Mat<K, 1> y = w.Lz_factor.solve(Mat<K, 1>(Z * m));
  Tv.noalias() = Z.transpose() * y;
  const Vec7 w_v = v - Tv;
  const Vec7 Mw = m - w.ZM.transpose() * y;
  const Vec7 s = Zdot.transpose() * y;
  Mat<K, 1> rhs = Zdot * Mw;
  rhs.noalias() += Z * (Mdot * w_v);
  rhs.noalias() -= w.ZM * s;
  Tdot_v = s;
  Tdot_v.noalias() += Z.transpose() * w.Lz_factor.solve(rhs);
}

// dT/dt z for z in the range of Z^T (the rows of every lower level's basis): then T z = z,
// the w = z - T z of projected_velocity() vanishes and dT/dt z = (I - T) Zdot^T c with
// z = Z^T c. For Ott's basis c is z on the b columns (ott non-null); otherwise
// c = Lz^-1 Z M z.
template <int K, class Ott>
[[nodiscard]] Vec7 projected_velocity_in_range(const Mat<K, 7>& Z, const Mat<K, 7>& Zdot,
                                               const ProjectorWork<K>& w, const Ott* ott,
                                               const Mat7& M, const Vec7& z) noexcept {
  Mat<K, 1> c;
  if (ott != nullptr) {
    for (int k = 0; k < K; ++k) c(k) = z(ott->b_cols[static_cast<std::size_t>(k)]);
  } else {
    c = w.Lz_factor.solve(Mat<K, 1>(Z * (M * z)));
  }
  const Vec7 s = Zdot.transpose() * c;
  const Mat<K, 1> t = w.Lz_factor.solve(Mat<K, 1>(w.ZM * s));
  Vec7 out = s;
  out.noalias() -= Z.transpose() * t;
  return out;
}

// ---------------------------------------------------------------------------
// Per-level workspace. N = n_i, Maug = rows of J_aug,i (levels 1..i), Kabove = rows of
// the basis Z_{i-1} of the level above (1, unused, for the first level).
template <int N, int Maug, int Kabove>
struct LevelWork {
  static constexpr int kDim = N;
  static constexpr int kAug = Maug;
  static constexpr int kNull = 7 - Maug;
  static constexpr int kAbove = Kabove;
  Mat<N, 7> J = Mat<N, 7>::Zero(), Jdot = Mat<N, 7>::Zero();  // task rows and dJ/dt
  Mat<N, 7> Jbar = Mat<N, 7>::Zero();                         // eq. 6: J_i T_{i-1}
  Mat<N, 1> bias = Mat<N, 1>::Zero();                         // dJbar_i/dt qd (eq. 19)
  Mat<N, 1> velocity = Mat<N, 1>::Zero();    // Jbar_i qd: the task velocity, decoupled coords
  Mat<Maug, 7> Jaug = Mat<Maug, 7>::Zero();  // eq. 7
  Mat<kNull, 7> Z = Mat<kNull, 7>::Zero(), Z_dot = Mat<kNull, 7>::Zero();  // eq. 8
  ProjectorWork<Kabove> above;          // projector of Z_{i-1} (levels i > 1)
  Mat<N, N> A = Mat<N, N>::Identity();  // Jbar M^-1 Jbar^T
  Cholesky<N> inertia_factor;           // of Lambda_i^-1 = A + delta^2 I (DLS)
  BasisWork<Maug> basis_work;
  double singularity = 0.0;
  bool damped = false;
  BasisMethod basis = BasisMethod::kOtt;
};

// Null-space level r: Lambda_r = Z M Z^T (n_r x n_r), Jbar_r = Lambda_r^-1 Z M (eq. 6,
// null_space_jbar()), Jbar_r^# = Z^T (eq. 11).
template <int Nr>
struct NullLevelWork {
  // Z_{r-1} (a copy); Z_dot is zero when project() left it unformed (ChainOutputs::kCycle,
  // null_space_zdot_times()).
  Mat<Nr, 7> Z = Mat<Nr, 7>::Zero(), Z_dot = Mat<Nr, 7>::Zero();
  ProjectorWork<Nr> proj;  // Z M and Lambda_r = Z M Z^T with its factor
};

// Jbar_r = Lambda_r^-1 Z M (eq. 6, i = r), for logs and tests: the torque law applies it
// through the factor of Lambda_r and Z M (task_law.hpp), so the cycle does not form it.
template <int Nr>
[[nodiscard]] Mat<Nr, 7> null_space_jbar(const NullLevelWork<Nr>& n) noexcept {
  return n.proj.Lz_factor.solve(n.proj.ZM);
}

namespace detail {
template <class Stack, class Seq>
struct LevelTupleImpl;
template <class Stack, std::size_t... I>
struct LevelTupleImpl<Stack, std::index_sequence<I...>> {
  using type = std::tuple<LevelWork<Stack::kDims[I], Stack::aug_dim(static_cast<int>(I)),
                                    (I == 0 ? 1 : 7 - Stack::aug_dim(static_cast<int>(I) - 1))>...>;
};
}  // namespace detail

template <class Stack>
struct Projection {
  using Levels = typename detail::LevelTupleImpl<
      Stack, std::make_index_sequence<static_cast<std::size_t>(Stack::kMainLevels)>>::type;
  Levels levels;
  NullLevelWork<Stack::kNullDim> null;
  Cholesky<7> M_factor;  // the one factor of M per cycle: every solve with M uses it
  Mat7 M = Mat7::Identity();
  Mat7 M_dot = Mat7::Zero();
  Vec7 qd = Vec7::Zero();
  Vec7 momentum = Vec7::Zero();  // M qd (also the observer's p, eq. 21)

  template <int I>
  auto& level() noexcept {
    return std::get<static_cast<std::size_t>(I)>(levels);
  }
  template <int I>
  const auto& level() const noexcept {
    return std::get<static_cast<std::size_t>(I)>(levels);
  }
};

// dJbar_i/dt v for level i of a projected chain (after project(); m = M v): the bias of
// eq. 19 for v = qd, and the columns of dJ_aug/dt Z^T for the basis of the next level.
// dJbar_i/dt = dJ_i/dt T_{i-1} + J_i dT_{i-1}/dt (T_0 = I).
template <int I, class Stack>
[[nodiscard]] auto jbar_dot_times(const Projection<Stack>& p, const Vec7& v,
                                  const Vec7& m) noexcept {
  const auto& L = p.template level<I>();
  using LW = std::remove_cvref_t<decltype(L)>;
  Mat<LW::kDim, 1> out;
  if constexpr (I == 0) {
    (void)m;
    out.noalias() = L.Jdot * v;
  } else {
    const auto& U = p.template level<I - 1>();
    Vec7 Tv, Tdot_v;
    projected_velocity(U.Z, U.Z_dot, L.above, p.M_dot, v, m, Tv, Tdot_v);
    out.noalias() = L.Jdot * Tv;
    out.noalias() += L.J * Tdot_v;
  }
  return out;
}

// dJbar_i/dt z for z in the range of Z_{i-1}^T (projected_velocity_in_range()).
template <int I, class Stack>
[[nodiscard]] auto jbar_dot_times_in_range(const Projection<Stack>& p, const Vec7& z) noexcept {
  const auto& L = p.template level<I>();
  using LW = std::remove_cvref_t<decltype(L)>;
  Mat<LW::kDim, 1> out;
  out.noalias() = L.Jdot * z;  // T_{i-1} z = z
  if constexpr (I > 0) {
    const auto& U = p.template level<I - 1>();
    const auto* ott = U.basis == BasisMethod::kOtt ? &U.basis_work : nullptr;
    out.noalias() += L.J * projected_velocity_in_range(U.Z, U.Z_dot, L.above, ott, p.M, z);
  }
  return out;
}

// dJ_aug,i/dt V (eq. 7 differentiated) for a 7 x c matrix V, column by column. in_range:
// every column of V lies in the range of Z_{i-1}^T (true for the rows of Z_i, hence for
// every level above it too), which skips the parts of dT/dt that vanish there.
template <int I, class Stack, int C>
[[nodiscard]] auto jaug_dot_times(const Projection<Stack>& p, const Mat<7, C>& V,
                                  bool in_range) noexcept {
  const auto& L = p.template level<I>();
  using LW = std::remove_cvref_t<decltype(L)>;
  constexpr int Maug = LW::kAug;
  constexpr int N = LW::kDim;
  Mat<Maug, C> out;
  if constexpr (I == 0) {
    out.noalias() = L.Jdot * V;
  } else {
    out.template topRows<Maug - N>() = jaug_dot_times<I - 1>(p, V, in_range);
    for (int c = 0; c < C; ++c) {
      const Vec7 v = V.col(c);
      out.col(c).template bottomRows<N>() =
          in_range ? jbar_dot_times_in_range<I>(p, v) : jbar_dot_times<I>(p, v, Vec7(p.M * v));
    }
  }
  return out;
}

// Zdot_r v for the null level's basis Z_r = Z_I (I the last main level), whether or not
// project() formed Zdot_r (issue 23: eq. 26 reads Zdot_r only in this one product, so the
// cycle leaves it unformed, ChainOutputs::kCycle). For Ott's basis Zdot_I(k, a_c) =
// -(J_a^-1 D)(c, k) with D = dJ_aug,I/dt Z_I^T (null_space_basis()), so
//   Zdot_I v = -D^T J_a^-T v_a = -Z_I (dJ_aug,I/dt)^T u,   u = J_a^-T v_a.
// The rows of Z_I lie in the range of every Z_{j-1}^T above, where level j's rows of
// dJ_aug,I/dt act as E_j = Jdot_j + J_j (I - T_{j-1}) Zdot_{j-1}^T S_j, S_j z the
// coordinates of z in Z_{j-1} (jbar_dot_times_in_range()); hence, with u_j level j's rows,
//   (dJ_aug,I/dt)^T u = sum_j Jdot_j^T u_j + S_j^T Zdot_{j-1} (I - T_{j-1})^T J_j^T u_j,
//   (I - T)^T y = y - (Z M)^T Lz^-1 Z y,   S^T w = w on the b columns (Ott) or (Z M)^T Lz^-1 w:
// one transposed pass down the chain instead of the K columns of D and their solves.
template <class Stack>
[[nodiscard]] Mat<Stack::kNullDim, 1> null_space_zdot_times(const Projection<Stack>& p,
                                                            const Vec7& v) noexcept {
  constexpr int I = Stack::kMainLevels - 1;
  const auto& last = p.template level<I>();
  if (last.basis_work.zdot_formed) return p.null.Z_dot * v;
  constexpr int Ma = std::remove_cvref_t<decltype(last)>::kAug;
  const auto& bw = last.basis_work;
  Mat<Ma, 1> va;
  for (int c = 0; c < Ma; ++c) va(c) = v(bw.a_cols[static_cast<std::size_t>(c)]);
  const Mat<Ma, 1> u = bw.lu.solve_transposed(va);
  Vec7 g = Vec7::Zero();
  for_each_level<Stack>([&](auto level) {
    constexpr int j = decltype(level)::value;
    const auto& L = p.template level<j>();
    using LW = std::remove_cvref_t<decltype(L)>;
    constexpr int N = LW::kDim;
    const Mat<N, 1> uj = u.template segment<N>(LW::kAug - N);
    g.noalias() += L.Jdot.transpose() * uj;
    if constexpr (j > 0) {
      constexpr int K = LW::kAbove;
      const auto& U = p.template level<j - 1>();
      Vec7 y = L.J.transpose() * uj;
      const Mat<K, 1> t = L.above.Lz_factor.solve(Mat<K, 1>(U.Z * y));
      y.noalias() -= L.above.ZM.transpose() * t;  // (I - T_{j-1})^T J_j^T u_j
      const Mat<K, 1> w = U.Z_dot * y;
      if (U.basis == BasisMethod::kOtt) {
        for (int k = 0; k < K; ++k) g(U.basis_work.b_cols[static_cast<std::size_t>(k)]) += w(k);
      } else {
        g.noalias() += L.above.ZM.transpose() * L.above.Lz_factor.solve(w);
      }
    }
  });
  return -(last.Z * g);
}

// What project() forms beyond what the torque law reads: kCycle leaves the null level's
// basis derivative Zdot_r unformed (Ott's basis; null_space_zdot_times() applies it), kAll
// forms it as well (logs, tests).
enum class ChainOutputs : std::uint8_t { kAll, kCycle };

// Runs the chain for all levels. Before the call, set p.M, p.M_dot, p.qd and each level's
// J and Jdot. Each level records whether it was regular (LevelWork::damped, ::basis).
template <class Stack>
void project(const BasisConfig<Stack::kMainLevels>& basis_cfg, const DlsConfig& dls_cfg,
             Projection<Stack>& p, ChainOutputs outputs = ChainOutputs::kAll) noexcept {
  p.M_factor.compute(p.M);
  p.momentum.noalias() = p.M * p.qd;
  for_each_level<Stack>([&](auto level) {
    constexpr int i = decltype(level)::value;
    auto& L = p.template level<i>();
    using LW = std::remove_reference_t<decltype(L)>;
    constexpr int N = LW::kDim;
    constexpr int Maug = LW::kAug;
    if constexpr (i == 0) {
      // eq. 6, i = 1: Jbar_1 = J_1; A = J M^-1 J^T = Y^T P^-1 Y with M = U P U^T and
      // Y = U^-1 J^T.
      L.Jbar = L.J;
      L.Jaug = L.Jbar;
      Mat<7, N> Y = L.J.transpose();
      for (int c = 0; c < N; ++c) p.M_factor.solve_unit_lower_in_place(Y.col(c));
      const Mat<7, N> Ys = p.M_factor.inv_pivot.asDiagonal() * Y;
      for (int r = 0; r < N; ++r)
        for (int c = 0; c <= r; ++c) {
          const double v = Y.col(r).dot(Ys.col(c));
          L.A(r, c) = v;
          L.A(c, r) = v;
        }
    } else {
      auto& U = p.template level<i - 1>();
      constexpr int K = LW::kAbove;
      // eq. 6, 1 < i < r: Jbar_i = J_i T_{i-1} = (W Lz^-1) Z M with W = J_i Z^T.
      if (U.basis == BasisMethod::kOtt) {
        projector(U.basis_work, p.M, L.above);
      } else {
        projector<K>(U.Z, p.M, L.above);
      }
      const Mat<N, K> W = L.J * U.Z.transpose();
      const Mat<K, N> VT = L.above.Lz_factor.solve(Mat<K, N>(W.transpose()));  // Lz^-1 W^T
      L.Jbar.noalias() = VT.transpose() * L.above.ZM;
      // Jbar M^-1 Jbar^T = W Lz^-1 W^T (T M^-1 T^T = Z^T Lz^-1 Z).
      for (int r = 0; r < N; ++r)
        for (int c = 0; c <= r; ++c) {
          const double v = W.row(r).dot(VT.col(c));
          L.A(r, c) = v;
          L.A(c, r) = v;
        }
      // eq. 7
      L.Jaug.template topRows<Maug - N>() = U.Jaug;
      L.Jaug.template bottomRows<N>() = L.Jbar;
    }
    // The task velocity Jbar_i qd and the bias dJbar_i/dt qd of eq. 19 (M qd: the momentum).
    L.velocity.noalias() = L.Jbar * p.qd;
    L.bias = jbar_dot_times<i>(p, p.qd, p.momentum);
    // eq. 8, with dJ_aug/dt Z^T from the chain
    // The rows of Z_i lie in the range of Z_{i-1}^T; the identity of the SVD path does not.
    const auto jdot_times = [&](const auto& V) {
      return jaug_dot_times<i>(p, V, std::remove_cvref_t<decltype(V)>::ColsAtCompileTime != 7);
    };
    const bool form_zdot = outputs == ChainOutputs::kAll || i + 1 < Stack::kMainLevels;
    L.basis = null_space_basis<Maug>(L.Jaug, jdot_times,
                                     basis_cfg.ott_columns[static_cast<std::size_t>(i)],
                                     basis_cfg.svd_rcond, L.basis_work, L.Z, L.Z_dot, form_zdot);
    // eq. 4 (bars), damped (Remark 4)
    L.singularity = damped_task_factor<N>(L.A, dls_cfg, L.inertia_factor, L.damped);
  });

  // Level r: Z_{r-1}, Lambda_r = Z M Z^T and its factor (Jbar_r: null_space_jbar()).
  auto& last = p.template level<Stack::kMainLevels - 1>();
  auto& n = p.null;
  n.Z = last.Z;
  n.Z_dot = last.Z_dot;
  if (last.basis == BasisMethod::kOtt) {
    projector(last.basis_work, p.M, n.proj);
  } else {
    projector<Stack::kNullDim>(n.Z, p.M, n.proj);
  }
}

// Lambda_i of a projected level (eq. 4 with bars, damped): for logs and tests; the cycle
// solves with its factor instead.
template <int N, int Maug, int K>
[[nodiscard]] Mat<N, N> task_inertia(const LevelWork<N, Maug, K>& L) noexcept {
  return L.inertia_factor.inverse();
}

}  // namespace lwrctl::firmware
