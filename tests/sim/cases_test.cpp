// The paper's three cases, closed loop (firmware controller on the Bullet plant), on
// shortened versions of the scenario files: one push far from the task points (A) and
// one at a task point (B), each 1.3 s with 0.3 s ramps. Bounds refer to the constant
// part of the pushes ("all.hold": 0.3 s after the ramp-up until the ramp-down).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "short_scenarios.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;

using test::shortened;

json run(const Scenario& s, bool observer) {
  RunOptions ro;
  ro.observer = observer;
  ro.progress = false;
  ro.plots = false;
  return run_scenario(s, ro);
}

double hold_max(const json& summary, std::size_t task) {
  return summary["tasks"][task]["windows"]["all.hold"]["max"].get<double>();
}
double hold_rms(const json& summary, std::size_t task) {
  return summary["tasks"][task]["windows"]["all.hold"]["rms"].get<double>();
}
// RMS over the push intervals, ramps included.
double push_rms(const json& summary, std::size_t task) {
  return summary["tasks"][task]["windows"]["pushes"]["rms"].get<double>();
}

// Stated bounds (docs/results.md): during constant pushes, with the observer,
// positions within 0.2 mm, force within 0.5 N, orientation |eps| within 1e-3.
double bound(const json& task) {
  const std::string kind = task["kind"];
  if (kind == "force") return 0.5;
  if (kind == "orientation") return 1e-3;
  return 0.2e-3;
}

class Cases : public ::testing::TestWithParam<const char*> {};

TEST_P(Cases, WithObserverErrorsStayBelowBoundsDuringConstantPushes) {
  const Scenario s = shortened(GetParam());
  const json r = run(s, true);
  for (std::size_t i = 0; i < r["tasks"].size(); ++i) {
    const json& t = r["tasks"][i];
    EXPECT_LT(hold_max(r, i), bound(t)) << t["label"];
    RecordProperty(t["label"].get<std::string>() + "_hold_max", std::to_string(hold_max(r, i)));
  }
  EXPECT_TRUE(r["safety"]["events"].empty()) << r["safety"].dump();
  if (s.stack == StackKind::kCaseI) {
    // The force reaches -5 N (within 0.1 N) before the first push and stays there.
    const json& f = r["force"];
    EXPECT_GT(f["settle_time_0p1N"].get<double>(), 0.0);
    EXPECT_LT(f["settle_time_0p1N"].get<double>(), 1.5);
    EXPECT_LT(std::abs(f["final_error"].get<double>()), 0.1);
  }
}

TEST_P(Cases, WithoutObserverTheSamePushesLeaveErrorsAtLeastThreeTimesLarger) {
  const Scenario s = shortened(GetParam());
  const json with = run(s, true), without = run(s, false);
  for (std::size_t i = 0; i < with["tasks"].size(); ++i) {
    // Over the push intervals (ramps included) and over their constant parts.
    const double ratio = push_rms(without, i) / push_rms(with, i);
    const double hold_ratio = hold_rms(without, i) / hold_rms(with, i);
    EXPECT_GT(ratio, 3.0) << with["tasks"][i]["label"];
    // The force loop's own recovery (about 1 s) dominates its constant-push window, where
    // the ratio is smaller (3.3 measured); positions and orientation: above 3 there too.
    if (with["tasks"][i]["kind"] != "force") {
      EXPECT_GT(hold_ratio, 3.0) << with["tasks"][i]["label"];
    }
    RecordProperty(with["tasks"][i]["label"].get<std::string>() + "_ratio", std::to_string(ratio));
    std::printf("  %s %s: RMS over the pushes %.3g with, %.3g without, ratio %.1f (constant part: %.1f)\n",
                GetParam(), with["tasks"][i]["label"].get<std::string>().c_str(), push_rms(with, i),
                push_rms(without, i), ratio, hold_ratio);
  }
}

TEST_P(Cases, ObserverTracksTheTrueExternalTorque) {
  const Scenario s = shortened(GetParam());
  const json r = run(s, true);
  const json& w = r["observer"]["windows"];
  // Constant pushes: error below 0.05 N m and 2% of the true torque (a few N m).
  EXPECT_GT(w["all.hold"]["rms_true"].get<double>(), 2.0);
  EXPECT_LT(w["all.hold"]["rms_error"].get<double>(), 0.05);
  EXPECT_LT(w["all.hold"]["rms_error"].get<double>(), 0.02 * w["all.hold"]["rms_true"].get<double>());
  // Whole run including the ramps (the first-order lag 1/K_obs): below 10% of the peak.
  EXPECT_LT(w["all"]["rms_error"].get<double>(), 0.1 * w["all"]["max_true"].get<double>());
  if (s.stack == StackKind::kCaseI) {
    // The intentional contact (about 2.7 N m of joint torque at -5 N) is excluded.
    EXPECT_GT(w["A"]["rms_contact_torque"].get<double>(), 2.0);
    EXPECT_LT(w["all.hold"]["rms_error"].get<double>(), 0.02 * w["A"]["rms_contact_torque"].get<double>());
  }
}

TEST_P(Cases, WithMassErrorAndFrictionTheObserverStillMeetsLooserBounds) {
  Scenario s = shortened(GetParam());
  s.plant.mismatch.mass_scale = 1.1;  // every link 10% heavier than the model
  s.plant.mismatch.viscous = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.05, 0.02).finished();
  s.plant.mismatch.coulomb = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.05, 0.02).finished();
  const json r = run(s, true);
  const json without = run(s, false);
  for (std::size_t i = 0; i < r["tasks"].size(); ++i) {
    const json& t = r["tasks"][i];
    // Looser: 5x the nominal bounds (1 mm, 2.5 N, 5e-3).
    EXPECT_LT(hold_max(r, i), 5 * bound(t)) << t["label"];
    // and still far better than without the observer on the same mismatched plant
    EXPECT_GT(push_rms(without, i) / push_rms(r, i), 3.0) << t["label"];
    std::printf("  %s %s mismatch: hold max %.3g (bound %.3g), ratio over the pushes %.1f\n", GetParam(),
                t["label"].get<std::string>().c_str(), hold_max(r, i), 5 * bound(t),
                push_rms(without, i) / push_rms(r, i));
  }
}

// Issue 8: the worst corners of the stability margin (docs/controller.md): the plant's
// masses and inertias at 0.6x and 1.5x the model's, two cycles of sensor delay,
// friction, encoder quantization and noise. No velocity-limit event, no safe hold, no
// fallback, and the tasks still within 5x the nominal bounds.
TEST_P(Cases, WorstCornersOfTheStabilityMarginStayStable) {
  for (const double scale : {0.6, 1.5}) {
    Scenario s = shortened(GetParam());
    s.plant.mismatch.mass_scale = scale;
    // Friction graded with the drive size, as in the test above.
    s.plant.mismatch.viscous = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.05, 0.02).finished();
    s.plant.mismatch.coulomb = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.05, 0.02).finished();
    s.plant.sensor.delay_cycles = 2;
    s.plant.sensor.encoder_counts_per_rev = 1 << 20;
    s.plant.sensor.q_noise = 1e-5;
    s.plant.sensor.qd_noise = 2e-3;
    s.plant.sensor.force_noise = 0.05;
    const json r = run(s, true);
    const json& events = r["safety"]["events"];
    EXPECT_FALSE(events.contains("velocity_limit")) << scale << ": " << events.dump();
    EXPECT_FALSE(events.contains("velocity_glitch")) << scale << ": " << events.dump();
    EXPECT_EQ(r["result"]["status"], "ok") << scale << ": " << r["result"].dump();
    const double peak = r["safety"]["peak_velocity"]["ratio_to_limit"];
    EXPECT_LT(peak, 0.5) << scale;
    for (std::size_t i = 0; i < r["tasks"].size(); ++i) {
      const json& t = r["tasks"][i];
      EXPECT_LT(hold_max(r, i), 5 * bound(t)) << scale << " " << t["label"];
      std::printf(
          "  %s %.1fx, 2 cycles late, friction, 2^20 counts, noise: %s hold max %.3g "
          "(bound %.3g), peak |qd|/qd_max %.2f\n",
          GetParam(), scale, t["label"].get<std::string>().c_str(), hold_max(r, i), 5 * bound(t),
          peak);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Paper, Cases, ::testing::Values("case1", "case2", "case3"));

TEST(Cases, PushFarFromTheTasksMovesTheJointsMoreThanAPushAtATaskPoint) {
  // Section 5.4: the configuration yields compliantly to pushes away from the task
  // points (A) and not to pushes at them (B).
  for (const char* name : {"case1", "case3"}) {
    const json r = run(shortened(name), true);
    const double a = r["null_space"]["windows"]["A"]["max_deviation"];
    const double b = r["null_space"]["windows"]["B"]["max_deviation"];
    EXPECT_GT(a, 3 * b) << name;
    EXPECT_GT(a, 0.05) << name;  // visibly compliant: more than 3 degrees
  }
}

}  // namespace
}  // namespace lwrctl::sim
