// The controller's heavy decompositions, instantiated once (linalg.hpp says why).
// Every matrix here has a fixed maximum size, so nothing reaches the heap; products use
// lazyProduct() so that Eigen's blocked GEMM kernels (which reference the allocator for
// large sizes) are never instantiated for the embedded build.
#include "lwrctl/firmware/linalg.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

namespace lwrctl::firmware::linalg {
namespace {

using Index = Eigen::Index;

}  // namespace

void svd_null_space_basis(const Rows& J, const Rows& Jdot, Rows& Z, Rows& Zdot) noexcept {
  // One-sided (Hestenes) Jacobi SVD: rotate the 7 columns of B = J V pairwise from the
  // right until they are mutually orthogonal. Then J V = [U S, 0], the column norms are
  // the singular values and the columns of V with the smallest norms span the null
  // space. Plain loops on fixed-maximum-size data: unlike Eigen's JacobiSVD on
  // dynamically sized rows, this pulls no GEMM kernel (and with it no malloc) into the
  // embedded library, and it works on J itself, so the condition number is not squared.
  const Index m = J.rows();
  const Index k = 7 - m;
  Rows B = J;
  Eigen::Matrix<double, 7, 7> V = Eigen::Matrix<double, 7, 7>::Identity();
  for (int sweep = 0; sweep < 40; ++sweep) {
    bool rotated = false;
    for (Index p = 0; p < 7; ++p) {
      for (Index q = p + 1; q < 7; ++q) {
        const double alpha = B.col(p).squaredNorm();
        const double beta = B.col(q).squaredNorm();
        const double gamma = B.col(p).dot(B.col(q));
        if (!(std::abs(gamma) > 1e-15 * std::sqrt(alpha * beta)) || gamma == 0.0) continue;
        rotated = true;
        const double zeta = (beta - alpha) / (2.0 * gamma);
        const double t =
            (zeta >= 0.0 ? 1.0 : -1.0) / (std::abs(zeta) + std::sqrt(1.0 + zeta * zeta));
        const double c = 1.0 / std::sqrt(1.0 + t * t);
        const double s = c * t;
        for (Index r = 0; r < m; ++r) {
          const double bp = B(r, p);
          const double bq = B(r, q);
          B(r, p) = c * bp - s * bq;
          B(r, q) = s * bp + c * bq;
        }
        for (Index r = 0; r < 7; ++r) {
          const double vp = V(r, p);
          const double vq = V(r, q);
          V(r, p) = c * vp - s * vq;
          V(r, q) = s * vp + c * vq;
        }
      }
    }
    if (!rotated) break;
  }
  // Order the columns by singular value, largest first (selection sort on 7 entries).
  std::array<Index, 7> order{0, 1, 2, 3, 4, 5, 6};
  std::array<double, 7> sigma2{};
  for (Index i = 0; i < 7; ++i) sigma2[static_cast<std::size_t>(i)] = B.col(i).squaredNorm();
  const auto sq = [&](Index c) { return sigma2[static_cast<std::size_t>(c)]; };
  for (std::size_t i = 0; i < 7; ++i)
    for (std::size_t j = i + 1; j < 7; ++j)
      if (sq(order[j]) > sq(order[i])) std::swap(order[i], order[j]);
  Z.resize(k, 7);
  for (Index i = 0; i < k; ++i)
    Z.row(i) = V.col(order[static_cast<std::size_t>(m + i)]).transpose();
  // Zdot^T = -J^+ (Jdot Z^T) with J^+ = sum_i v_i sigma_i / (sigma_i^2 + 1e-12) u_i^T
  // and u_i sigma_i = b_i: J^+ X = sum_i v_i b_i^T X / (sigma_i^2 + 1e-12).
  using MatSmall =
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxRows, kMaxRows>;
  const MatSmall JdotZt = Jdot.lazyProduct(Z.transpose());  // m x k
  Eigen::Matrix<double, 7, Eigen::Dynamic, Eigen::ColMajor, 7, kMaxRows> ZdotT =
      Eigen::Matrix<double, 7, Eigen::Dynamic, Eigen::ColMajor, 7, kMaxRows>::Zero(7, k);
  for (Index i = 0; i < m; ++i) {
    const Index c = order[static_cast<std::size_t>(i)];
    const double w = 1.0 / (sq(c) + 1e-12);
    ZdotT -= w * V.col(c).lazyProduct(B.col(c).transpose().lazyProduct(JdotZt));
  }
  Zdot = ZdotT.transpose();
}

namespace {

// loop_gain_shaping() for n <= 2 (the null spaces of the paper's cases) in closed form:
// the same arithmetic as the general path below (one Jacobi rotation diagonalizes a
// symmetric 2 x 2 matrix exactly), without its loops over dynamic sizes.
double loop_gain_shaping_small(const SquareView& L, const SquareView& G, SquareOut S) noexcept {
  const auto floor_of = [](double gamma) {
    return gamma > 1.0 ? 1.0 / gamma : (std::isfinite(gamma) ? 1.0 : 0.0);
  };
  if (L.rows() == 1) {
    const double linv = 1.0 / L(0, 0);
    const double sigma = floor_of(linv * G(0, 0) * linv);
    S(0, 0) = sigma < 1.0 ? L(0, 0) * sigma * linv : 1.0;
    return sigma;
  }
  // Linv = L^-1 (lower), A = Linv G Linv^T.
  const double i00 = 1.0 / L(0, 0);
  const double i11 = 1.0 / L(1, 1);
  const double i10 = -(L(1, 0) * i00) * i11;
  const double t00 = i00 * G(0, 0);
  const double t10 = i10 * G(0, 0) + i11 * G(1, 0), t11 = i10 * G(0, 1) + i11 * G(1, 1);
  double a00 = t00 * i00;
  double a10 = t10 * i00;
  double a11 = t10 * i10 + t11 * i11;
  double u00 = 1.0, u01 = 0.0, u10 = 0.0, u11 = 1.0;
  const double off = a10 * a10;
  if (off > 1e-30 * (a00 * a00 + a11 * a11) && a10 != 0.0) {
    const double theta = (a11 - a00) / (2.0 * a10);
    const double t =
        (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
    const double c = 1.0 / std::sqrt(t * t + 1.0);
    const double s = t * c;
    // A <- G^T A G with the rotation G = [c s; -s c] (the general path's two sweeps).
    const double b00 = c * a00 - s * a10, b01 = s * a00 + c * a10;
    const double b10 = c * a10 - s * a11, b11 = s * a10 + c * a11;
    a00 = c * b00 - s * b10;
    a11 = s * b01 + c * b11;
    u00 = c;
    u01 = s;
    u10 = -s;
    u11 = c;
  }
  const double s0 = floor_of(a00);
  const double s1 = floor_of(a11);
  if (!(s0 < 1.0 || s1 < 1.0)) {
    S.setIdentity();
    return 1.0;
  }
  // S = L (U diag(sigma) U^T) Linv.
  const double w00 = u00 * s0 * u00 + u01 * s1 * u01;
  const double w01 = u00 * s0 * u10 + u01 * s1 * u11;
  const double w11 = u10 * s0 * u10 + u11 * s1 * u11;
  const double lw00 = L(0, 0) * w00, lw01 = L(0, 0) * w01;
  const double lw10 = L(1, 0) * w00 + L(1, 1) * w01, lw11 = L(1, 0) * w01 + L(1, 1) * w11;
  S(0, 0) = lw00 * i00 + lw01 * i10;
  S(0, 1) = lw01 * i11;
  S(1, 0) = lw10 * i00 + lw11 * i10;
  S(1, 1) = lw11 * i11;
  return std::min(s0, s1);
}

}  // namespace

double loop_gain_shaping(const SquareView& L, const SquareView& G, SquareOut S) noexcept {
  const Index n = L.rows();
  if (n <= 2) return loop_gain_shaping_small(L, G, S);
  using Square = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxSquare,
                               kMaxSquare>;
  // Linv = L^-1 (forward substitution, column by column).
  Square Linv = Square::Zero(n, n);
  for (Index c = 0; c < n; ++c) {
    for (Index r = c; r < n; ++r) {
      double v = r == c ? 1.0 : 0.0;
      for (Index k = c; k < r; ++k) v -= L(r, k) * Linv(k, c);
      Linv(r, c) = v / L(r, r);
    }
  }
  // A = Linv G Linv^T (symmetric), by plain loops (no GEMM kernel, see the file comment).
  Square T = Square::Zero(n, n);
  for (Index r = 0; r < n; ++r)
    for (Index c = 0; c < n; ++c)
      for (Index k = 0; k <= r; ++k) T(r, c) += Linv(r, k) * G(k, c);
  Square A = Square::Zero(n, n);
  for (Index r = 0; r < n; ++r)
    for (Index c = 0; c <= r; ++c) {
      double v = 0.0;
      for (Index k = 0; k <= c; ++k) v += T(r, k) * Linv(c, k);
      A(r, c) = v;
      A(c, r) = v;
    }
  Square U = Square::Identity(n, n);
  // Cyclic Jacobi: rotate away every off-diagonal entry of A until they are negligible
  // (the diagonal converges quadratically to the eigenvalues), accumulating U.
  for (int sweep = 0; sweep < 30; ++sweep) {
    double off = 0.0;
    for (Index p = 0; p < n; ++p)
      for (Index q = p + 1; q < n; ++q) off += A(p, q) * A(p, q);
    if (!(off > 1e-30 * A.diagonal().squaredNorm())) break;
    for (Index p = 0; p < n; ++p) {
      for (Index q = p + 1; q < n; ++q) {
        if (A(p, q) == 0.0) continue;
        const double theta = (A(q, q) - A(p, p)) / (2.0 * A(p, q));
        const double t =
            (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0);
        const double s = t * c;
        for (Index r = 0; r < n; ++r) {  // A <- A G, U <- U G (columns p, q)
          const double arp = A(r, p);
          const double arq = A(r, q);
          A(r, p) = c * arp - s * arq;
          A(r, q) = s * arp + c * arq;
          const double urp = U(r, p);
          const double urq = U(r, q);
          U(r, p) = c * urp - s * urq;
          U(r, q) = s * urp + c * urq;
        }
        for (Index r = 0; r < n; ++r) {  // A <- G^T A (rows p, q)
          const double apr = A(p, r);
          const double aqr = A(q, r);
          A(p, r) = c * apr - s * aqr;
          A(q, r) = s * apr + c * aqr;
        }
      }
    }
  }
  std::array<double, kMaxSquare> sigma{};
  double sigma_min = 1.0;
  bool shaped = false;
  for (Index i = 0; i < n; ++i) {
    const double gamma = A(i, i);
    // A non-finite gamma (cannot happen for a finite, positive definite Lambda) gives
    // sigma = 0: no feedback on that mode rather than an unbounded one.
    const double v = gamma > 1.0 ? 1.0 / gamma : (std::isfinite(gamma) ? 1.0 : 0.0);
    sigma[static_cast<std::size_t>(i)] = v;
    if (v < 1.0) shaped = true;
    if (v < sigma_min) sigma_min = v;
  }
  if (!shaped) {
    S.setIdentity();
    return 1.0;
  }
  // S = L (U diag(sigma) U^T) Linv.
  Square W = Square::Zero(n, n);
  for (Index r = 0; r < n; ++r)
    for (Index c = 0; c < n; ++c)
      for (Index k = 0; k < n; ++k)
        W(r, c) += U(r, k) * sigma[static_cast<std::size_t>(k)] * U(c, k);
  Square LW = Square::Zero(n, n);
  for (Index r = 0; r < n; ++r)
    for (Index c = 0; c < n; ++c)
      for (Index k = 0; k <= r; ++k) LW(r, c) += L(r, k) * W(k, c);
  for (Index r = 0; r < n; ++r)
    for (Index c = 0; c < n; ++c) {
      double v = 0.0;
      for (Index k = c; k < n; ++k) v += LW(r, k) * Linv(k, c);
      S(r, c) = v;
    }
  return sigma_min;
}

}  // namespace lwrctl::firmware::linalg
