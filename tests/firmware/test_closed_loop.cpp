// Closed loop with the model as the plant (RK4 at 1 kHz, zero-order hold, a known
// constant tau_ext): Proposition 1, eq. 50, the "without observer" ratio, the force
// task against a spring-damper platform (eq. 40-41), and the model's projected
// Jacobian derivatives against a finite difference.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "controller_rig.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "projection_checks.hpp"
#include "stack_names.hpp"

namespace lwrctl::firmware {
namespace {

// The controller on the model plant, measuring the platform force when there is one.
template <class Stack>
using Loop = test::Rig<Stack>;
constexpr double kDt = Loop<CaseI>::kDt;

using test::max_task_error;

// Z_{r-1} (K_r,p q~ - tau_ext) at the current state (eq. 50).
template <class Stack>
double eq50_residual(const Controller<Stack>& c, const Vec7& q, const Vec7& tau_ext) {
  // eq. 50 with the stiffness the sampled loop acts with: S Z K q~ = Z tau_ext, where S
  // is the gain shaping of config.hpp (limits; S = I for modes heavy enough for their
  // gains, e.g. everywhere in Case II; joint 7's mode in Cases I and III is shaped).
  const Vec7 qerr = c.config().null_space.q_d - q;
  const auto& n = c.projection().null;
  Mat<Stack::kNullDim, Stack::kNullDim> S;
  (void)null_space_gain_shaping(n, c.config().null_space, c.config().loop, kDt, S);
  return (S * (n.Z * c.config().null_space.stiffness.cwiseProduct(qerr)) - n.Z * tau_ext).norm() /
         (n.Z * tau_ext).norm();
}

struct PushRun {
  double rms_after_transient = 0.0;  // tip error RMS over the push, after its first 0.2 s [m]
  double max_error = 0.0;            // max task error over the push [m]
  double final_error = 0.0;
  double final_observer_error = 0.0;  // |r + tau_ext| / |tau_ext| at the end
  double final_eq50 = 0.0;            // eq. 50 residual at the end of the push
  double final_speed = 0.0;
};

template <class Stack>
PushRun push_run(bool compensation, double push_time, double total_time) {
  Loop<Stack> L;
  L.cfg.observer.compensation = compensation;
  L.start();
  const Vec7 tau_ext = L.plant.push_torque(model::Frame::kLink3, Vec3(0.0, 20.0, 0.0));
  PushRun res;
  double sum2 = 0.0;
  int n = 0;
  const int steps = static_cast<int>(total_time / kDt);
  const int push_start = static_cast<int>(0.1 / kDt);
  const int push_end = push_start + static_cast<int>(push_time / kDt);
  for (int k = 0; k < steps; ++k) {
    L.plant.tau_ext = (k >= push_start && k < push_end) ? tau_ext : Vec7::Zero();
    const auto& out = L.cycle();
    EXPECT_EQ(out.mode, Mode::kTasks);
    const double e = max_task_error(out);
    if (k >= push_start && k < push_end) {
      res.max_error = std::max(res.max_error, e);
      if (k >= push_start + 200) {
        sum2 += e * e;
        ++n;
      }
    }
    if (k == push_end - 1) res.final_eq50 = eq50_residual(L.ctrl, L.plant.q, tau_ext);
    res.final_error = e;
    res.final_observer_error = (out.residual + L.plant.tau_ext).norm() / tau_ext.norm();
  }
  res.rms_after_transient = std::sqrt(sum2 / std::max(n, 1));
  res.final_speed = L.plant.qd.norm();
  return res;
}

template <class T>
class ClosedLoop : public ::testing::Test {};
TYPED_TEST_SUITE(ClosedLoop, test::PaperCases, test::StackNames);

// Proposition 1: under a constant tau_ext the task errors and the observer error
// go to zero; the null space settles where Z_{r-1}(K_r,p q~ - tau_ext) = 0 (eq. 50).
TYPED_TEST(ClosedLoop, Proposition1AndEquation50) {
  using Stack = TypeParam;
  Loop<Stack> L;
  if constexpr (Stack::kHasForceTask) {
    // Start touching the platform (zero force); the force task reaches f_d.
    L.plant.place_platform_at(L.cfg.null_space.q_d);
  }
  L.start();
  const Vec7 tau_ext = L.plant.push_torque(model::Frame::kLink3, Vec3(0.0, 20.0, 0.0));
  L.plant.tau_ext = tau_ext;
  double err = 0.0, obs = 0.0, ferr = 0.0, gain_scale = 1.0;
  for (int k = 0; k < 3000; ++k) {
    const auto& out = L.cycle();
    ASSERT_TRUE(out.tau.allFinite());
    gain_scale = out.null_space_gain_scale;
    err = max_task_error(out);
    obs = (out.residual + tau_ext).norm() / tau_ext.norm();
    ferr = std::abs(out.force_error);
  }
  const double eq50 = eq50_residual(L.ctrl, L.plant.q, tau_ext);
  std::printf(
      "final task error %.3g m, observer error %.3g, eq.50 residual %.3g, |qd| %.3g, "
      "null-space gain scale %.3g\n",
      err, obs, eq50, L.plant.qd.norm(), gain_scale);
  EXPECT_LT(err, 1e-5);
  EXPECT_LT(obs, 1e-3);
  EXPECT_LT(eq50, 1e-3);
  EXPECT_LT(L.plant.qd.norm(), 1e-3);
  if constexpr (Stack::kHasForceTask) {
    EXPECT_LT(ferr, 1e-3);
  }
}

// Without the observer compensation (the paper's "without observer" runs) the task
// errors stay non-zero under the same tau_ext, while eq. 50 still holds.
TEST(ClosedLoopCaseIII, CompensationRatio) {
  const PushRun with = push_run<CaseIII>(true, 2.0, 2.6);
  const PushRun without = push_run<CaseIII>(false, 2.0, 2.6);
  const double ratio = without.rms_after_transient / with.rms_after_transient;
  std::printf(
      "20 N push on link 3 for 2 s: max tip/wrist error %.3g mm with observer, %.3g mm "
      "without; RMS after 0.2 s ratio %.1f; final %.3g vs %.3g mm\n",
      1e3 * with.max_error, 1e3 * without.max_error, ratio, 1e3 * with.final_error,
      1e3 * without.final_error);
  std::printf("eq. 50 residual at the end of the push: %.3g with, %.3g without observer\n",
              with.final_eq50, without.final_eq50);
  EXPECT_GT(without.max_error, 3.0 * with.max_error);
  EXPECT_GT(ratio, 20.0);
  // The null space has no observer term: eq. 50 holds in both runs.
  EXPECT_LT(with.final_eq50, 1e-2);
  EXPECT_LT(without.final_eq50, 1e-2);
}

// Force task (Case I): f_d = -5 N against K_env = 5000 N/m, C_env = 50 N s/m.
TEST(ClosedLoopCaseI, ForceReachesDesiredAgainstPlatform) {
  Loop<CaseI> L;
  L.plant.place_platform_at(L.cfg.null_space.q_d);
  L.start();
  double settle = -1.0;
  double f_end = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const auto& out = L.cycle();
    const double f = L.plant.tip_force().z();
    if (std::abs(f + 5.0) > 0.1) {
      settle = -1.0;
    } else if (settle < 0.0) {
      settle = (k + 1) * kDt;
    }
    f_end = f;
    (void)out;
  }
  std::printf("force settles within 0.1 N of -5 N after %.3f s, final %.4f N\n", settle, f_end);
  EXPECT_GT(settle, 0.0);
  EXPECT_LT(settle, 1.0);
  EXPECT_NEAR(f_end, -5.0, 1e-3);
}

// eq. 13, 14, 15, idempotence of T_i and n_r on random states of the model, for each
// case's stack (the controller's own projection after start()).
TYPED_TEST(ClosedLoop, ProjectionIdentitiesOnRandomModelStates) {
  using Stack = TypeParam;
  std::mt19937 rng(42);
  const model::Params p = model::nominal_params();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto cfg = default_config<Stack>();
  int checked = 0;
  for (int trial = 0; trial < 100; ++trial) {
    Vec7 q, qd;
    for (int j = 0; j < 7; ++j) {
      q(j) = 0.8 * p.q_max(j) * u(rng);
      qd(j) = 0.5 * p.qd_max(j) * u(rng);
    }
    Controller<Stack> c(p);
    ASSERT_EQ(c.configure(cfg), Status::kOk);
    const Status st = c.start(q, qd, Vec3::Zero());
    if (st == Status::kSingularStart) continue;
    ASSERT_EQ(st, Status::kOk);
    ++checked;
    const auto& pr = c.projection();
    const Mat7 Minv = pr.M.inverse();
    Mat7 Jaug, Jinv;
    int row = 0;
    for_each_level<Stack>([&](auto level) {
      constexpr auto I = static_cast<std::size_t>(decltype(level)::value);
      const auto& L = pr.template level<static_cast<int>(I)>();
      constexpr int N = std::remove_reference_t<decltype(L)>::kDim;
      const Mat7 T = test::projector_matrix<static_cast<int>(I)>(pr);
      EXPECT_LT((T * T - T).cwiseAbs().maxCoeff(), 1e-8);
      const auto Jbar_pinv = test::jbar_pinv<static_cast<int>(I)>(pr);
      if constexpr (I > 0) {
        const auto& U = pr.template level<static_cast<int>(I) - 1>();
        EXPECT_LT((U.Jaug * Jbar_pinv).cwiseAbs().maxCoeff(), 1e-8);  // eq. 13
      }
      EXPECT_LT((null_space_jbar(pr.null) * Minv * L.Jbar.transpose()).cwiseAbs().maxCoeff(), 1e-8);
      Jaug.template middleRows<N>(row) = L.Jbar;
      Jinv.template middleCols<N>(row) = Jbar_pinv;
      row += N;
    });
    // eq. 14 between the two main levels
    const auto& L0 = pr.template level<0>();
    const auto& L1 = pr.template level<1>();
    EXPECT_LT((L1.Jbar * Minv * L0.Jbar.transpose()).cwiseAbs().maxCoeff(), 1e-8);
    Jaug.template bottomRows<Stack::kNullDim>() = null_space_jbar(pr.null);
    Jinv.template rightCols<Stack::kNullDim>() = pr.null.Z.transpose();
    EXPECT_LT((Jaug * Jinv - Mat7::Identity()).cwiseAbs().maxCoeff(), 1e-7);  // eq. 15
    EXPECT_EQ(pr.null.Z.rows(), 7 - Stack::kMainDim);                         // n_r
  }
  std::printf("checked %d of 100 random states\n", checked);
  EXPECT_GT(checked, 80);
}

// Model-based check of the derivative chain: dJbar_i/dt from the controller at
// (q, qd) against the central difference of Jbar_i(q +- h qd).
TEST(ClosedLoopCaseII, ProjectedJacobianDerivativeOnModel) {
  Controller<CaseII> c(model::nominal_params());
  auto cfg = default_config<CaseII>();
  ASSERT_EQ(c.configure(cfg), Status::kOk);
  Vec7 q = cfg.null_space.q_d;
  Vec7 qd;
  qd << 0.3, -0.2, 0.4, 0.1, -0.5, 0.2, 0.6;
  const double h = 1e-6;
  auto jbar_at = [&](const Vec7& qq, const Vec7& qqd) {
    Controller<CaseII> cc(model::nominal_params());
    EXPECT_EQ(cc.configure(cfg), Status::kOk);
    EXPECT_EQ(cc.start(qq, qqd, Vec3::Zero()), Status::kOk);
    return cc;
  };
  const auto c0 = jbar_at(q, qd);
  const auto cp = jbar_at(q + h * qd, qd);
  const auto cm = jbar_at(q - h * qd, qd);
  const auto fd2 =
      ((cp.projection().level<1>().Jbar - cm.projection().level<1>().Jbar) / (2 * h)).eval();
  EXPECT_LT((test::jbar_dot<1>(c0.projection()) - fd2).cwiseAbs().maxCoeff(), 1e-6);
  // the bias of eq. 19 is dJbar/dt qd (the chain forms only this product in the cycle)
  EXPECT_LT((c0.projection().level<1>().bias - fd2 * qd).cwiseAbs().maxCoeff(), 1e-6);
  const auto fdr =
      ((null_space_jbar(cp.projection().null) - null_space_jbar(cm.projection().null)) / (2 * h))
          .eval();
  EXPECT_LT((test::null_jbar_dot(c0.projection()) - fdr).cwiseAbs().maxCoeff() /
                (1.0 + fdr.cwiseAbs().maxCoeff()),
            1e-6);
  (void)c;
}

}  // namespace
}  // namespace lwrctl::firmware
