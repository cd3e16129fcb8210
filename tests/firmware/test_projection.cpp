// The projection chain on random SPD inertias and random Jacobians (no robot model):
// eq. 8, 13, 14, 15, idempotence of T_i, n_r, the time derivatives against a
// central finite difference, dLambda_r/dt = mu_r + mu_r^T, basis independence of
// the torque (Ott vs SVD basis) and the damped least squares.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cstdio>
#include <random>

#include "lwrctl/firmware/paper_cases.hpp"
#include "lwrctl/firmware/projection.hpp"
#include "lwrctl/firmware/task_law.hpp"
#include "projection_checks.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

// A random smooth state along a time parameter s: M(s) = M0 + s (C + C^T) + s^2 M2
// (so dM/ds = C + C^T at s = 0, like the Christoffel C of the model) and
// J(s) = J0 + s J1 + s^2 J2 for every level.
template <class Stack>
struct RandomCurve {
  Mat7 M0, C, M2;
  std::array<Mat67, 4> J0{}, J1{}, J2{};  // one 6x7 block per level (first rows used)

  explicit RandomCurve(std::mt19937& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    auto rnd = [&](auto& m) {
      for (int i = 0; i < m.rows(); ++i)
        for (int j = 0; j < m.cols(); ++j) m(i, j) = n(rng);
    };
    Mat7 A;
    rnd(A);
    M0 = A * A.transpose() + 0.5 * Mat7::Identity();
    rnd(C);
    rnd(M2);
    M2 = 0.1 * (M2 * M2.transpose());
    for (int l = 0; l < 4; ++l) {
      rnd(J0[static_cast<std::size_t>(l)]);
      rnd(J1[static_cast<std::size_t>(l)]);
      rnd(J2[static_cast<std::size_t>(l)]);
    }
  }

  void set(Projection<Stack>& p, double s) const {
    p.M = M0 + s * (C + C.transpose()) + s * s * M2;
    p.M_dot = (C + C.transpose()) + 2.0 * s * M2;
    for_each_level<Stack>([&](auto level) {
      constexpr auto I = static_cast<std::size_t>(decltype(level)::value);
      auto& L = p.template level<static_cast<int>(I)>();
      constexpr int N = std::remove_reference_t<decltype(L)>::kDim;
      L.J = (J0[I] + s * J1[I] + s * s * J2[I]).template topRows<N>();
      L.Jdot = (J1[I] + 2.0 * s * J2[I]).template topRows<N>();
    });
  }
};

template <class Stack>
BasisConfig<Stack::kMainLevels> ott_basis() {
  BasisConfig<Stack::kMainLevels> b{};
  for (int i = 0; i < Stack::kMainLevels; ++i)
    b.ott_columns[static_cast<std::size_t>(i)] =
        static_cast<std::uint8_t>((1u << Stack::aug_dim(i)) - 1u);  // first m columns
  b.svd_rcond = 1e-6;
  return b;
}

template <class Stack>
BasisConfig<Stack::kMainLevels> svd_basis() {
  auto b = ott_basis<Stack>();
  b.svd_rcond = 0.999999999;  // rcond <= 1 always: forces the SVD branch
  return b;
}

// J_aug,r = [Jbar_1; ...; Jbar_r] and [Jbar_1^# ... Jbar_r^#] (eq. 15).
template <class Stack>
void stack_all(const Projection<Stack>& p, Mat7& Jaug, Mat7& Jinv) {
  int row = 0;
  for_each_level<Stack>([&](auto level) {
    constexpr auto I = static_cast<std::size_t>(decltype(level)::value);
    const auto& L = p.template level<static_cast<int>(I)>();
    constexpr int N = std::remove_reference_t<decltype(L)>::kDim;
    Jaug.template middleRows<N>(row) = L.Jbar;
    Jinv.template middleCols<N>(row) = test::jbar_pinv<static_cast<int>(I)>(p);
    row += N;
  });
  Jaug.template bottomRows<Stack::kNullDim>() = null_space_jbar(p.null);
  Jinv.template rightCols<Stack::kNullDim>() = p.null.Z.transpose();  // eq. 11, i = r
}

template <class T>
class ProjectionTest : public ::testing::Test {};
TYPED_TEST_SUITE(ProjectionTest, test::PaperCases, test::StackNames);

TYPED_TEST(ProjectionTest, Equations8To15AndIdempotence) {
  using Stack = TypeParam;
  std::mt19937 rng(1234);
  DlsConfig dls{};
  dls.threshold = 1e-12;  // random well-conditioned data: no damping
  for (const bool use_svd : {false, true}) {
    for (int trial = 0; trial < 50; ++trial) {
      RandomCurve<Stack> curve(rng);
      Projection<Stack> p;
      curve.set(p, 0.0);
      const auto basis = use_svd ? svd_basis<Stack>() : ott_basis<Stack>();
      project<Stack>(basis, dls, p);
      const Mat7 Minv = p.M.inverse();
      EXPECT_EQ(Stack::kNullDim, 7 - Stack::kMainDim);
      EXPECT_EQ(p.null.Z.rows(), Stack::kNullDim);

      std::array<Eigen::Matrix<double, 6, 7>, 4> Jbars{};  // padded copies for eq. 14
      std::array<int, 4> dims{};
      for_each_level<Stack>([&](auto level) {
        constexpr auto I = static_cast<std::size_t>(decltype(level)::value);
        const auto& L = p.template level<static_cast<int>(I)>();
        using LW = std::remove_reference_t<decltype(L)>;
        constexpr int N = LW::kDim;
        // eq. 8: J_aug,i Z_i^T = 0, Z_i of full row rank 7 - m_i
        EXPECT_LT((L.Jaug * L.Z.transpose()).cwiseAbs().maxCoeff(), 1e-9);
        EXPECT_GT((L.Z * L.Z.transpose()).determinant(), 1e-9);
        // consistent basis derivative: J Zdot^T + Jdot Z^T = 0
        EXPECT_LT((L.Jaug * L.Z_dot.transpose() +
                   test::jaug_dot<static_cast<int>(I)>(p) * L.Z.transpose())
                      .cwiseAbs()
                      .maxCoeff(),
                  1e-8);
        // ... and the chain's product for the rows of Z (in the range of Z_{i-1}^T) agrees
        EXPECT_LT(
            (jaug_dot_times<static_cast<int>(I)>(p, Mat<7, LW::kNull>(L.Z.transpose()), true) -
             test::jaug_dot<static_cast<int>(I)>(p) * L.Z.transpose())
                .cwiseAbs()
                .maxCoeff(),
            1e-9);
        // T_{i-1} idempotent (i > 1) and T Z^T = Z^T of the level above; Jbar_i = J_i T_{i-1}
        const Mat7 T = test::projector_matrix<static_cast<int>(I)>(p);
        EXPECT_LT((T * T - T).cwiseAbs().maxCoeff(), 1e-9);
        EXPECT_LT((L.Jbar - L.J * T).cwiseAbs().maxCoeff(), 1e-9);
        if constexpr (I > 0) {
          const auto& U = p.template level<static_cast<int>(I) - 1>();
          EXPECT_LT((T * U.Z.transpose() - U.Z.transpose()).cwiseAbs().maxCoeff(), 1e-9);
          // eq. 13: J_aug,i-1 Jbar_i^# = 0
          EXPECT_LT((U.Jaug * test::jbar_pinv<static_cast<int>(I)>(p)).cwiseAbs().maxCoeff(), 1e-9);
        }
        // Lambda_i = (Jbar M^-1 Jbar^T)^-1 without damping
        EXPECT_LT((task_inertia(L) * (L.Jbar * Minv * L.Jbar.transpose()) - Mat<N, N>::Identity())
                      .cwiseAbs()
                      .maxCoeff(),
                  1e-8);
        Jbars[I].setZero();
        Jbars[I].template topRows<N>() = L.Jbar;
        dims[I] = N;
      });
      // eq. 13 for level r: J_aug,r-1 Jbar_r^# = J_aug,r-1 Z_{r-1}^T = 0
      const auto& last = p.template level<Stack::kMainLevels - 1>();
      EXPECT_LT((last.Jaug * p.null.Z.transpose()).cwiseAbs().maxCoeff(), 1e-9);
      // eq. 14: Jbar_j M^-1 Jbar_i^T = 0 for i != j (main levels and level r)
      for (int i = 0; i < Stack::kMainLevels; ++i) {
        const auto Ji =
            Jbars[static_cast<std::size_t>(i)].topRows(dims[static_cast<std::size_t>(i)]);
        for (int j = 0; j < Stack::kMainLevels; ++j) {
          if (i == j) continue;
          const auto Jj =
              Jbars[static_cast<std::size_t>(j)].topRows(dims[static_cast<std::size_t>(j)]);
          EXPECT_LT((Jj * Minv * Ji.transpose()).cwiseAbs().maxCoeff(), 1e-9);
        }
        EXPECT_LT((null_space_jbar(p.null) * Minv * Ji.transpose()).cwiseAbs().maxCoeff(), 1e-9);
      }
      // eq. 15: J_aug,r^-1 = [Jbar_1^# ... Jbar_r^#]
      Mat7 Jaug, Jinv;
      stack_all(p, Jaug, Jinv);
      EXPECT_LT((Jaug * Jinv - Mat7::Identity()).cwiseAbs().maxCoeff(), 1e-8);
      EXPECT_LT((Jinv * Jaug - Mat7::Identity()).cwiseAbs().maxCoeff(), 1e-8);
      // Lambda_r = Z M Z^T and Jbar_r = Lambda_r^-1 Z M (eq. 6, i = r)
      EXPECT_LT((p.null.proj.Lz - p.null.Z * p.M * p.null.Z.transpose()).cwiseAbs().maxCoeff(),
                1e-9);
      EXPECT_LT((p.null.proj.Lz * null_space_jbar(p.null) - p.null.Z * p.M).cwiseAbs().maxCoeff(),
                1e-9);
    }
  }
}

// d/dt of Jbar_i (basis independent), of Jbar_r and Lambda_r (Ott basis: a smooth
// function of the state) against a fourth-order central difference with step 1e-4
// (truncation ~h^4, round-off ~1e-12).
TYPED_TEST(ProjectionTest, DerivativesMatchFiniteDifference) {
  using Stack = TypeParam;
  std::mt19937 rng(99);
  DlsConfig dls{};
  dls.threshold = 1e-12;
  const double h = 1e-4;
  const auto basis = ott_basis<Stack>();
  for (int trial = 0; trial < 30; ++trial) {
    RandomCurve<Stack> curve(rng);
    Projection<Stack> p0, p1, m1, p2, m2;
    curve.set(p0, 0.0);
    curve.set(p1, h);
    curve.set(m1, -h);
    curve.set(p2, 2 * h);
    curve.set(m2, -2 * h);
    for (auto* p : {&p0, &p1, &m1, &p2, &m2}) project<Stack>(basis, dls, *p);
    // (8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / (12 h)
    auto d4 = [&](auto get) {
      return ((8.0 * (get(p1) - get(m1)) - (get(p2) - get(m2))) / (12.0 * h)).eval();
    };
    for_each_level<Stack>([&](auto level) {
      constexpr auto I = static_cast<std::size_t>(decltype(level)::value);
      constexpr int i = static_cast<int>(I);
      const auto& L = p0.template level<i>();
      const Projection<Stack>& L_owner = p0;
      const auto fd = d4([](const Projection<Stack>& p) { return p.template level<i>().Jbar; });
      const double scale = 1.0 + fd.cwiseAbs().maxCoeff();
      EXPECT_LT((test::jbar_dot<i>(L_owner) - fd).cwiseAbs().maxCoeff() / scale, 1e-6)
          << "level " << i;
      // the bias of eq. 19 is dJbar/dt qd
      EXPECT_LT((L.bias - test::jbar_dot<i>(L_owner) * p0.qd).cwiseAbs().maxCoeff() / scale, 1e-9);
      const auto fdz = d4([](const Projection<Stack>& p) { return p.template level<i>().Z; });
      EXPECT_LT((L.Z_dot - fdz).cwiseAbs().maxCoeff() / (1.0 + fdz.cwiseAbs().maxCoeff()), 1e-6);
    });
    const auto fdr = d4([](const Projection<Stack>& p) { return null_space_jbar(p.null); });
    const auto Jbar_r_dot = test::null_jbar_dot(p0);
    const auto Lambda_r_dot = test::null_lambda_dot(p0);
    EXPECT_LT((Jbar_r_dot - fdr).cwiseAbs().maxCoeff() / (1.0 + fdr.cwiseAbs().maxCoeff()), 1e-6);
    const auto fdl = d4([](const Projection<Stack>& p) { return p.null.proj.Lz; });
    EXPECT_LT((Lambda_r_dot - fdl).cwiseAbs().maxCoeff() / (1.0 + fdl.cwiseAbs().maxCoeff()), 1e-6);
    // mu_r = Z C Z^T - Lambda_r dJbar_r/dt Z^T as a matrix: dLambda_r/dt = mu_r + mu_r^T
    const auto& n = p0.null;
    const auto mu =
        (n.Z * curve.C * n.Z.transpose() - n.proj.Lz * Jbar_r_dot * n.Z.transpose()).eval();
    EXPECT_LT((Lambda_r_dot - mu - mu.transpose()).cwiseAbs().maxCoeff() /
                  (1.0 + Lambda_r_dot.cwiseAbs().maxCoeff()),
              1e-9);
  }
}

// The torque of every level, including the null space with the joint-space D and
// K_r,p, is the same for the Ott and the SVD basis.
TYPED_TEST(ProjectionTest, TorqueIsBasisIndependent) {
  using Stack = TypeParam;
  std::mt19937 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  DlsConfig dls{};
  dls.threshold = 1e-12;
  NullSpaceConfig ns{};
  ns.damping << 6, 5, 4, 3, 2, 1, 0.5;
  ns.stiffness << 30, 20, 10, 10, 5, 5, 2;
  int shaped = 0;
  for (int trial = 0; trial < 30; ++trial) {
    RandomCurve<Stack> curve(rng);
    Projection<Stack> po, ps;
    curve.set(po, 0.0);
    curve.set(ps, 0.0);
    Vec7 qd, qerr, r;
    for (int j = 0; j < 7; ++j) {
      qd(j) = n01(rng);
      qerr(j) = n01(rng);
      r(j) = n01(rng);
    }
    po.qd = qd;
    ps.qd = qd;
    project<Stack>(ott_basis<Stack>(), dls, po);
    project<Stack>(svd_basis<Stack>(), dls, ps);
    ASSERT_EQ(po.template level<0>().basis, BasisMethod::kOtt);
    ASSERT_EQ(ps.template level<0>().basis, BasisMethod::kSvd);
    const Vec7 mdot_qd = po.M_dot * qd;
    const Vec7 minv_r = po.M.inverse() * r;
    // As configured (S = I) and with the gain shaping of the sampled loop, which is
    // active at this long cycle time: the same torque in both bases.
    constexpr int Nr = Stack::kNullDim;
    using MatR = Mat<Nr, Nr>;
    MatR So, Ss;
    const double scale_o = null_space_gain_shaping(po.null, ns, LoopDesign{}, 0.5, So);
    const double scale_s = null_space_gain_shaping(ps.null, ns, LoopDesign{}, 0.5, Ss);
    EXPECT_NEAR(scale_o, scale_s, 1e-9 * scale_o);
    if (scale_o < 1.0) ++shaped;
    for (const auto& [So_, Ss_] : {std::pair<MatR, MatR>{MatR::Identity(), MatR::Identity()},
                                   std::pair<MatR, MatR>{So, Ss}}) {
      Vec7 to = Vec7::Zero(), ts = Vec7::Zero();
      add_null_space_torque(po, curve.C, mdot_qd, qerr, ns, So_, to);
      add_null_space_torque(ps, curve.C, mdot_qd, qerr, ns, Ss_, ts);
      EXPECT_LT((to - ts).cwiseAbs().maxCoeff() / (1.0 + to.cwiseAbs().maxCoeff()), 1e-9);
      // ... and equal to eq. 26 in eq. 19 written out with the matrices (the firmware
      // evaluates it with products of vectors only, task_law.hpp):
      //   Jbar_r^T [ -mu_r nu + S (-B_r nu + Z K q~) - Lambda_r dJbar_r/dt qd ]
      const auto& n = po.null;
      const auto Jd = test::null_jbar_dot(po);
      const Mat<Nr, 1> nu = null_space_jbar(n) * qd;
      const MatR mu = n.Z * curve.C * n.Z.transpose() - n.proj.Lz * Jd * n.Z.transpose();
      const MatR B = n.Z * ns.damping.asDiagonal() * n.Z.transpose();
      const Mat<Nr, 1> f = -mu * nu + So_ * (-B * nu + n.Z * ns.stiffness.cwiseProduct(qerr)) -
                           n.proj.Lz * (Jd * qd);
      const Vec7 expected = null_space_jbar(n).transpose() * f;
      EXPECT_LT((to - expected).cwiseAbs().maxCoeff() / (1.0 + expected.cwiseAbs().maxCoeff()),
                1e-9);
    }
    for_each_level<Stack>([&](auto level) {
      constexpr auto I = static_cast<std::size_t>(decltype(level)::value);
      constexpr int i = static_cast<int>(I);
      const auto& Lo = po.template level<i>();
      const auto& Ls = ps.template level<i>();
      constexpr int N = std::remove_reference_t<decltype(Lo)>::kDim;
      Mat<N, 1> acc;
      for (int k = 0; k < N; ++k) acc(k) = n01(rng);
      Vec7 a = Vec7::Zero(), b = Vec7::Zero();
      add_level_torque(Lo, Mat<N, 1>(acc + observer_compensation(Lo, minv_r)), a);
      add_level_torque(Ls, Mat<N, 1>(acc + observer_compensation(Ls, minv_r)), b);
      EXPECT_LT((a - b).cwiseAbs().maxCoeff() / (1.0 + a.cwiseAbs().maxCoeff()), 1e-9);
      // eq. 19 with the compensation of eq. 23-25 written out: Jbar^T Lambda (acc -
      // Lambda^-1 Jbar^#T r - dJbar/dt qd)
      const auto Lambda = task_inertia(Lo);
      const Vec7 expected = Lo.Jbar.transpose() * (Lambda * (acc - test::jbar_dot<i>(po) * qd) -
                                                   test::jbar_pinv<i>(po).transpose() * r);
      EXPECT_LT((a - expected).cwiseAbs().maxCoeff() / (1.0 + expected.cwiseAbs().maxCoeff()),
                1e-9);
    });
  }
  EXPECT_GT(shaped, 0);  // the shaped case was exercised
}

// Sum of the observer compensation over the main levels is -(I - Jbar_r^T Z) r: the
// null space gets none (so eq. 50 holds with or without the observer).
TYPED_TEST(ProjectionTest, CompensationLeavesNullSpaceUntouched) {
  using Stack = TypeParam;
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0.0, 1.0);
  DlsConfig dls{};
  dls.threshold = 1e-12;
  RandomCurve<Stack> curve(rng);
  Projection<Stack> p;
  curve.set(p, 0.0);
  project<Stack>(ott_basis<Stack>(), dls, p);
  Vec7 r;
  for (int j = 0; j < 7; ++j) r(j) = n01(rng);
  Vec7 tau = Vec7::Zero();
  const Vec7 minv_r = p.M.inverse() * r;
  for_each_level<Stack>([&](auto level) {
    const auto& L = p.template level<decltype(level)::value>();
    add_level_torque(L, observer_compensation(L, minv_r), tau);
  });
  // qd = 0, so the dJbar/dt qd terms vanish and only the compensation remains.
  const Vec7 expected = -(Mat7::Identity() - null_space_jbar(p.null).transpose() * p.null.Z) * r;
  EXPECT_LT((tau - expected).cwiseAbs().maxCoeff(), 1e-9);
  // Generalized force seen by the null space (Jbar_r^#T = Z): Z tau = -Z r + (Z Jbar_r^T) Z r = 0.
  EXPECT_LT((p.null.Z * tau).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(DampedLeastSquares, ContinuousAndBounded) {
  DlsConfig cfg{};
  cfg.threshold = 1e-2;
  cfg.max_damping = 1e-2;
  Cholesky<2> w;
  Mat<2, 2> Lambda;
  bool damped = false;
  // Lambda = (A + delta^2 I)^-1 from the factor the cycle solves with.
  const auto damped_task_inertia = [&](const Mat<2, 2>& A_, Mat<2, 2>& Lambda_, bool& d) {
    const double s_ = damped_task_factor<2>(A_, cfg, w, d);
    Lambda_ = w.inverse();
    return s_;
  };
  // Well conditioned: exact inverse.
  Mat<2, 2> A;
  A << 2.0, 0.3, 0.3, 1.0;
  const double s = damped_task_inertia(A, Lambda, damped);
  EXPECT_FALSE(damped);
  EXPECT_NEAR(s, 1.0 - 0.09 / 2.0, 1e-12);  // second Cholesky pivot
  EXPECT_LT((Lambda * A - Mat<2, 2>::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  // Exactly singular: finite and bounded by 1 / max_damping.
  A << 1.0, 1.0, 1.0, 1.0;
  (void)damped_task_inertia(A, Lambda, damped);
  EXPECT_TRUE(damped);
  EXPECT_TRUE(Lambda.allFinite());
  Eigen::SelfAdjointEigenSolver<Mat<2, 2>> es(Lambda);
  EXPECT_LE(es.eigenvalues().maxCoeff(), 1.0 / cfg.max_damping + 1e-9);
  // Continuity across the threshold: s just above / below gives the same Lambda.
  auto at = [&](double pivot) {
    Mat<2, 2> B;
    B << 1.0, 0.0, 0.0, pivot;
    Mat<2, 2> Lb;
    bool d = false;
    (void)damped_task_inertia(B, Lb, d);
    return Lb;
  };
  EXPECT_LT((at(cfg.threshold * (1 + 1e-9)) - at(cfg.threshold * (1 - 1e-9))).norm(), 1e-4);
  // Monotone: below the threshold Lambda(2,2) stays below 1/pivot.
  EXPECT_LT(at(1e-3)(1, 1), 1e3);
}

// The pivoted LU of Ott's J_a (pivoted_lu.hpp): its solve against Eigen's, and the bound
// that decides the basis in most cycles: inverse_norm1_upper_bound() >= ||A^-1||_1 on
// random, badly scaled and nearly singular matrices (a bound below the exact norm would
// pick Ott's basis where the exact rcond picks the SVD).
template <int M>
void check_lu_bound(std::mt19937& rng) {
  std::normal_distribution<double> n01(0.0, 1.0);
  using Sq = Eigen::Matrix<double, M, M>;
  using V = Eigen::Matrix<double, M, 1>;
  double worst_ratio = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    Sq A;
    for (int i = 0; i < M; ++i)
      for (int j = 0; j < M; ++j) A(i, j) = n01(rng);
    if (trial % 3 == 1) A.row(trial % M) *= 1e-4;               // badly scaled
    if (trial % 3 == 2) A.col(0) = A.col(1) + 1e-7 * A.col(0);  // nearly singular
    PivotedLu<M> lu;
    lu.compute(A);
    ASSERT_FALSE(lu.singular);
    const Sq inv = A.inverse();
    const double exact = inv.cwiseAbs().colwise().sum().maxCoeff();
    const double bound = lu.inverse_norm1_upper_bound();
    EXPECT_GE(bound, exact * (1.0 - 1e-12)) << "trial " << trial;
    worst_ratio = std::max(worst_ratio, bound / exact);
    V b;
    for (int i = 0; i < M; ++i) b(i) = n01(rng);
    const V x = lu.solve(b);
    EXPECT_LT((A * x - b).cwiseAbs().maxCoeff(), 1e-9 * (1.0 + exact) * (1.0 + b.norm()));
    const V xt = lu.solve_transposed(b);  // null_space_zdot_times()
    EXPECT_LT((A.transpose() * xt - b).cwiseAbs().maxCoeff(),
              1e-9 * (1.0 + exact) * (1.0 + b.norm()));
  }
  // Not a vacuous bound: within a modest factor of the norm on these matrices.
  EXPECT_LT(worst_ratio, 1e4);
}

// The cycle's chain (ChainOutputs::kCycle) leaves the null level's Zdot_r unformed and
// applies it by the transposed pass of null_space_zdot_times(): the product equals the
// formed Zdot_r's to round-off, for Ott's basis (the transposed pass) and the SVD basis
// (formed either way), on the paper's stacks and on a one-level and a three-level stack
// (the pass's sum over the levels above), and every other output of the chain is the same.
using OneLevel = TaskStack<Level<PositionTask<TaskPoint::kToolTip, axis::kXYZ>>>;
using ThreeLevels = TaskStack<Level<PositionTask<TaskPoint::kToolTip, axis::kXY>>,
                              Level<PositionTask<TaskPoint::kWrist, axis::kXY>>,
                              Level<PositionTask<TaskPoint::kToolTip, axis::kZ>>>;
using ZdotStacks = ::testing::Types<CaseI, CaseII, CaseIII, OneLevel, ThreeLevels>;
template <class T>
class NullSpaceZdot : public ::testing::Test {};
TYPED_TEST_SUITE(NullSpaceZdot, ZdotStacks, test::StackNames);

TYPED_TEST(NullSpaceZdot, CycleChainAppliesTheUnformedDerivative) {
  using Stack = TypeParam;
  std::mt19937 rng(4711);
  std::normal_distribution<double> n01(0.0, 1.0);
  DlsConfig dls{};
  dls.threshold = 1e-12;
  int transposed = 0;
  double worst = 0.0;
  for (const bool use_svd : {false, true}) {
    for (int trial = 0; trial < 40; ++trial) {
      RandomCurve<Stack> curve(rng);
      Projection<Stack> all, cycle;
      curve.set(all, 0.0);
      curve.set(cycle, 0.0);
      const auto basis = use_svd ? svd_basis<Stack>() : ott_basis<Stack>();
      project<Stack>(basis, dls, all, ChainOutputs::kAll);
      project<Stack>(basis, dls, cycle, ChainOutputs::kCycle);
      constexpr int I = Stack::kMainLevels - 1;
      const bool unformed = !cycle.template level<I>().basis_work.zdot_formed;
      EXPECT_EQ(unformed, !use_svd);
      EXPECT_TRUE(all.template level<I>().basis_work.zdot_formed);
      if (unformed) ++transposed;
      EXPECT_EQ(cycle.null.Z, all.null.Z);
      EXPECT_EQ(cycle.null.proj.Lz, all.null.proj.Lz);
      for_each_level<Stack>([&](auto level) {
        constexpr int i = decltype(level)::value;
        EXPECT_EQ(cycle.template level<i>().bias, all.template level<i>().bias);
        EXPECT_EQ(cycle.template level<i>().Jbar, all.template level<i>().Jbar);
      });
      for (int k = 0; k < 5; ++k) {
        Vec7 v;
        for (int j = 0; j < 7; ++j) v(j) = n01(rng);
        const auto expected = (all.null.Z_dot * v).eval();
        const auto got = null_space_zdot_times(cycle, v);
        // Round-off of the same chain in another order: relative eps times the condition
        // of the bases' J_a (rcond: each basis's own 1-norm measure, the smallest over the
        // levels; 1 for the SVD basis, where the product is the formed one's).
        double rcond = 1.0;
        for_each_level<Stack>([&](auto level) {
          constexpr int i = decltype(level)::value;
          if (unformed) rcond = std::min(rcond, cycle.template level<i>().basis_work.rcond);
        });
        const double err = (got - expected).cwiseAbs().maxCoeff() /
                           (1.0 + all.null.Z_dot.cwiseAbs().maxCoeff() * v.cwiseAbs().maxCoeff());
        EXPECT_LT(err * rcond, 5e-14) << (use_svd ? "svd" : "ott") << " trial " << trial
                                      << " rcond " << rcond << " error " << err;
        worst = std::max(worst, err * rcond);
        EXPECT_EQ(null_space_zdot_times(all, v), expected);  // formed: the stored Zdot_r
      }
    }
  }
  EXPECT_EQ(transposed, 40);
  std::printf("worst error x rcond %.3g\n", worst);
}

TEST(PivotedLu, InverseNormBoundAndSolve) {
  std::mt19937 rng(23);
  check_lu_bound<3>(rng);
  check_lu_bound<5>(rng);
}

}  // namespace
}  // namespace lwrctl::firmware
