// The firmware controller against the independent KDL / dynamic-Eigen reference
// (bench/step/reference): same torques to 1e-9 on random states near the paper poses
// and along closed-loop runs, for the three paper cases. Agreement measure:
// max_j |a_j - b_j| / max(1, max_j |b_j|) (rel_diff in bench/step/step_cases.hpp, the
// set-up this test shares with the benchmark and the callgrind driver of bench/step).
#include <gtest/gtest.h>

#include <cstdio>

#include "stack_names.hpp"
#include "step_cases.hpp"

namespace {

using namespace lwrctl::bench;

constexpr double kTol = 1e-9;

// --- The reference's model terms against the generated model ---------------------------
TEST(ReferenceModel, KdlTermsAndPolarizedCoriolisMatchGeneratedModel) {
  const ref::Robot robot = ref::load_robot(kParamsPath);
  ref::Dynamics dynamics(robot);
  const mdl::Params p = mdl::nominal_params();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst_C = 0.0, worst_cv = 0.0, worst_other = 0.0;
  for (int n = 0; n < 50; ++n) {
    mdl::Vec7 q, qd;
    for (int j = 0; j < 7; ++j) {
      q(j) = 0.9 * p.q_max(j) * u(rng);
      qd(j) = 1.5 * u(rng);
    }
    mdl::Workspace ws{};
    mdl::update_dynamics(p, ws, q, qd);
    mdl::Mat67 Jt, Jw, Jdt, Jdw;
    mdl::point_jacobian(ws, mdl::Frame::kTool, mdl::Vec3::Zero(), Jt);
    mdl::point_jacobian(ws, mdl::Frame::kWrist, mdl::Vec3::Zero(), Jw);
    mdl::point_jacobian_dot(ws, mdl::Frame::kTool, mdl::Vec3::Zero(), Jdt);
    mdl::point_jacobian_dot(ws, mdl::Frame::kWrist, mdl::Vec3::Zero(), Jdw);
    ref::ModelTerms t;
    dynamics.compute(dyn(q), dyn(qd), t);
    auto rel = [](const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
      return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
    };
    // Polarization gives the Christoffel matrix: equal to the generated C (not just C qd).
    worst_C = std::max(worst_C, rel(t.C, ws.C));
    // ... and C(q, qd) qd is KDL's own Coriolis vector.
    worst_cv = std::max(worst_cv, rel(t.C * dyn(qd), dynamics.coriolis_vector(dyn(q), dyn(qd))));
    for (double e : {rel(t.M, ws.M), rel(t.g, ws.g), rel(t.J_tip, Jt), rel(t.J_wrist, Jw),
                     rel(t.Jdot_tip, Jdt), rel(t.Jdot_wrist, Jdw),
                     rel(t.p_tip, ws.frame[mdl::index(mdl::Frame::kTool)].p),
                     rel(t.p_wrist, ws.frame[mdl::index(mdl::Frame::kWrist)].p),
                     rel(t.R_tip, ws.frame[mdl::index(mdl::Frame::kTool)].R)})
      worst_other = std::max(worst_other, e);
  }
  std::printf("reference vs generated model: C %.2e, C qd vs KDL %.2e, M/g/J/Jdot/FK %.2e\n",
              worst_C, worst_cv, worst_other);
  EXPECT_LT(worst_C, 1e-12);
  EXPECT_LT(worst_cv, 1e-12);
  EXPECT_LT(worst_other, 1e-12);
}

// --- Firmware vs reference --------------------------------------------------------------
struct Comparison {
  double tau = 0.0, tau_command = 0.0, residual = 0.0;
  int cycles = 0, saturated = 0, svd = 0, damped = 0;
  int basis_mismatch = 0, damped_mismatch = 0, saturation_mismatch = 0, not_tasks = 0;
};

template <class Stack>
void compare_cycle(const fw::Output<Stack>& a, const ref::Output& b, Comparison& c) {
  c.tau = std::max(c.tau, rel_diff(dyn(a.tau), b.tau));
  c.tau_command = std::max(c.tau_command, rel_diff(dyn(a.tau_command), b.tau_command));
  c.residual = std::max(c.residual, rel_diff(dyn(a.residual), b.residual));
  ++c.cycles;
  if (a.status.saturated_joints != 0) ++c.saturated;
  if ((a.status.saturated_joints != 0) != b.saturated) ++c.saturation_mismatch;
  if (a.mode != fw::Mode::kTasks) ++c.not_tasks;
  for (std::size_t i = 0; i < a.basis.size(); ++i) {
    const bool svd = a.basis[i] == fw::BasisMethod::kSvd;
    if (svd) ++c.svd;
    if (svd != b.svd_basis[i]) ++c.basis_mismatch;
  }
  const bool damped = a.status.has(fw::Flag::kSingular);
  bool ref_damped = false;
  for (bool d : b.damped) ref_damped = ref_damped || d;
  if (damped) ++c.damped;
  if (damped != ref_damped) ++c.damped_mismatch;
}

void expect_agreement(const Comparison& c, const char* what) {
  std::printf("%-34s cycles %5d  tau %.2e  tau_cmd %.2e  r %.2e  (saturated %d, svd %d, dls %d)\n",
              what, c.cycles, c.tau, c.tau_command, c.residual, c.saturated, c.svd, c.damped);
  EXPECT_LT(c.tau, kTol) << what;
  EXPECT_LT(c.tau_command, kTol) << what;
  EXPECT_LT(c.residual, kTol) << what;
  EXPECT_EQ(c.basis_mismatch, 0) << what;
  EXPECT_EQ(c.damped_mismatch, 0) << what;
  EXPECT_EQ(c.saturation_mismatch, 0) << what;
  EXPECT_EQ(c.not_tasks, 0) << what << ": the comparison covers the nominal regime (eq. 19)";
}

template <class Stack>
class StepVsReference : public ::testing::Test {};
TYPED_TEST_SUITE(StepVsReference, lwrctl::test::PaperCases, lwrctl::test::StackNames);

// 300 random states near the paper pose; from each, start() and three cycles along a
// short random path, so the residual r_{k-1} and the force integral enter cycles 2 and 3.
// With start_at_q_d, start() is at the paper pose at rest instead (for configurations
// that start() would reject at the random state, e.g. DLS active), and the section 5.4
// fallback is off (the large first residual must not switch to joint impedance).
template <class Stack>
Comparison random_state_comparison(fw::Config<Stack> cfg, const ref::Config& rcfg,
                                   std::uint64_t seed, bool start_at_q_d = false) {
  const ref::Robot robot = ref::load_robot(kParamsPath);
  const mdl::Params p = mdl::nominal_params();
  if (start_at_q_d) cfg.fallback.enabled = false;
  fw::Controller<Stack> fw_ctrl(p);
  EXPECT_EQ(fw_ctrl.configure(cfg), fw::Status::kOk);
  ref::Controller ref_ctrl(robot, rcfg);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Comparison c;
  int accepted = 0, rejected = 0;
  while (accepted < 300 && rejected < 300) {
    State s = random_state(cfg, rng);
    const mdl::Vec7 q0 = start_at_q_d ? cfg.null_space.q_d : s.q;
    const mdl::Vec7 qd0 = start_at_q_d ? mdl::Vec7::Zero() : s.qd;
    if (fw_ctrl.start(q0, qd0, s.f) != fw::Status::kOk) {  // e.g. singular start pose
      ++rejected;
      continue;
    }
    ++accepted;
    ref_ctrl.start(dyn(q0), dyn(qd0));
    for (int k = 0; k < 3; ++k) {
      const fw::Output<Stack>& a = fw_ctrl.step({s.q, s.qd, s.f, s.dt});
      const ref::Output& b = ref_ctrl.step(dyn(s.q), dyn(s.qd), s.f, s.dt);
      compare_cycle(a, b, c);
      mdl::Vec7 acc;
      for (int j = 0; j < 7; ++j) acc(j) = 5.0 * u(rng);
      s.q += s.qd * s.dt;
      s.qd += acc * s.dt;
      s.f += mdl::Vec3(0.1 * u(rng), 0.1 * u(rng), 0.5 * u(rng));
    }
  }
  EXPECT_EQ(accepted, 300) << "start() rejected " << rejected << " random states";
  return c;
}

template <class Stack>
Comparison random_state_comparison(const fw::Config<Stack>& cfg, std::uint64_t seed,
                                   bool start_at_q_d = false) {
  return random_state_comparison(cfg, reference_config(cfg), seed, start_at_q_d);
}

TYPED_TEST(StepVsReference, RandomStatesTrapezoidObserver) {
  const auto cfg = case_config<TypeParam>();
  expect_agreement(random_state_comparison(cfg, 11), "random states, trapezoid");
}

// The other observer variants: Euler, Algorithm 1's torque timing, no compensation.
TYPED_TEST(StepVsReference, RandomStatesObserverVariants) {
  auto cfg = case_config<TypeParam>();
  cfg.observer.discretization = fw::ObserverDiscretization::kEuler;
  cfg.observer.gain = fw::Vec7::Constant(100.0);
  expect_agreement(random_state_comparison(cfg, 12), "random states, Euler K_obs = 100");
  cfg.observer.torque_timing = fw::ObserverTorqueTiming::kAlgorithm1;
  expect_agreement(random_state_comparison(cfg, 13), "random states, Euler, Algorithm 1 tau");
  cfg.observer.discretization = fw::ObserverDiscretization::kTrapezoid;
  expect_agreement(random_state_comparison(cfg, 17), "random states, trapezoid, Alg. 1 tau");
  cfg.observer.compensation = false;
  expect_agreement(random_state_comparison(cfg, 18), "random states, no compensation");
}

// The SVD fallback basis on both sides (svd_rcond close to 1 rejects Ott's partition).
TYPED_TEST(StepVsReference, RandomStatesSvdBasis) {
  auto cfg = case_config<TypeParam>();
  cfg.basis.svd_rcond = 0.99;
  const Comparison c = random_state_comparison(cfg, 14);
  expect_agreement(c, "random states, SVD basis");
  EXPECT_GT(c.svd, c.cycles / 2) << "the SVD path must actually run";
}

// The paper's law as printed (issue 18): LoopDesign::shaping = false gives eq. 26 with S = I,
// checked against the reference with no shaping at all. The default (shaped) law differs
// from it exactly where a mode is too light for its gains; the share of such states per
// case is what docs/controller.md reports.
TYPED_TEST(StepVsReference, PaperLawUnshapedByConfiguration) {
  using Stack = TypeParam;
  auto cfg = case_config<Stack>();
  cfg.loop.shaping = false;
  expect_agreement(random_state_comparison(cfg, 19), "random states, shaping off (eq. 26)");
  // The shaped firmware against the unshaped reference: counts the states that are shaped.
  const auto shaped = case_config<Stack>();
  fw::Controller<Stack> c(mdl::nominal_params());
  ASSERT_EQ(c.configure(shaped), fw::Status::kOk);
  const ref::Robot robot = ref::load_robot(kParamsPath);  // the controller keeps a reference
  ref::Controller unshaped(robot, reference_config(cfg));
  std::mt19937_64 rng(20);
  int states = 0, scaled = 0, differ = 0;
  while (states < 200) {
    const State s = random_state(shaped, rng);
    if (c.start(s.q, s.qd, s.f) != fw::Status::kOk) continue;
    unshaped.start(dyn(s.q), dyn(s.qd));
    ++states;
    const auto& a = c.step({s.q, s.qd, s.f, s.dt});
    const ref::Output& b = unshaped.step(dyn(s.q), dyn(s.qd), s.f, s.dt);
    const bool is_scaled = a.null_space_gain_scale < 1.0;
    const bool is_different = rel_diff(dyn(a.tau_command), b.tau_command) > kTol;
    scaled += is_scaled ? 1 : 0;
    differ += is_different ? 1 : 0;
    EXPECT_EQ(is_scaled, is_different) << "the shaping changes the torque exactly where it scales";
  }
  std::printf("%s: %d of %d random states shaped (null-space gain scale < 1)\n",
              lwrctl::test::StackNames::GetName<Stack>(0).c_str(), scaled, states);
}

// Firmware on the SVD basis, reference on Ott's: the torque does not depend on the
// null-space basis (docs/controller.md; B_r and K_r,p are defined in joint space).
TYPED_TEST(StepVsReference, TorqueIndependentOfNullSpaceBasis) {
  auto cfg = case_config<TypeParam>();
  const ref::Config ott = reference_config(cfg);
  cfg.basis.svd_rcond = 0.99;
  Comparison c = random_state_comparison(cfg, ott, 15);
  EXPECT_GT(c.svd, c.cycles / 2);
  c.basis_mismatch = 0;  // expected here: the two sides use different bases on purpose
  expect_agreement(c, "firmware SVD basis vs reference Ott");
}

// Damped least squares (Remark 4) active: threshold just below the singularity measure of
// the paper pose (measured, so start() there is regular), random states around it.
TYPED_TEST(StepVsReference, RandomStatesDampedLeastSquares) {
  using Stack = TypeParam;
  auto cfg = case_config<Stack>();
  fw::Controller<Stack> probe(mdl::nominal_params());
  ASSERT_EQ(probe.configure(cfg), fw::Status::kOk);
  ASSERT_EQ(probe.start(cfg.null_space.q_d, mdl::Vec7::Zero(), mdl::Vec3::Zero()), fw::Status::kOk);
  const auto& out = probe.step({cfg.null_space.q_d, mdl::Vec7::Zero(), mdl::Vec3::Zero(), 1e-3});
  double s_min = out.singularity_measure[0];
  for (double s : out.singularity_measure) s_min = std::min(s_min, s);
  cfg.dls.threshold = 0.95 * s_min;
  cfg.dls.max_damping = 0.5 * s_min;
  const Comparison c = random_state_comparison(cfg, 16, /*start_at_q_d=*/true);
  expect_agreement(c, "random states, DLS");
  EXPECT_GT(c.damped, c.cycles / 10) << "the DLS path must actually run";
}

// A 1 s closed-loop run (firmware on the model plant, push on link 3, contact for Case I)
// replayed by the reference: observer, force integral and anti-windup states must track.
TYPED_TEST(StepVsReference, ClosedLoopSequence) {
  using Stack = TypeParam;
  const std::vector<State> states = closed_loop_states<Stack>(1000, 21);
  ASSERT_EQ(states.size(), 1000u);
  const ref::Robot robot = ref::load_robot(kParamsPath);
  const auto cfg = case_config<Stack>();
  fw::Controller<Stack> fw_ctrl(mdl::nominal_params());
  ASSERT_EQ(fw_ctrl.configure(cfg), fw::Status::kOk);
  ASSERT_EQ(fw_ctrl.start(states[0].q, states[0].qd, states[0].f), fw::Status::kOk);
  ref::Controller ref_ctrl(robot, reference_config(cfg));
  ref_ctrl.start(dyn(states[0].q), dyn(states[0].qd));
  Comparison c;
  double r_max = 0.0, integral_max = 0.0;
  for (const State& s : states) {
    const fw::Output<Stack>& a = fw_ctrl.step({s.q, s.qd, s.f, s.dt});
    const ref::Output& b = ref_ctrl.step(dyn(s.q), dyn(s.qd), s.f, s.dt);
    compare_cycle(a, b, c);
    r_max = std::max(r_max, a.residual.cwiseAbs().maxCoeff());
    integral_max = std::max(integral_max, std::abs(a.force_integral));
  }
  expect_agreement(c, "closed loop, 1000 cycles");
  // The run exercises the observer (the push shows in r) and, with a force task, the integral.
  EXPECT_GT(r_max, 1.0);
  if (Stack::kHasForceTask) {
    EXPECT_GT(integral_max, 0.1);
  }
}

}  // namespace
