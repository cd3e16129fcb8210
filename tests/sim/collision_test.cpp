// Real impacts (issue 12): the impactor's ground truth from Bullet's contact manifolds,
// the firmware's detection residual against it, and a small seeded run of the collision
// study (sim_host/src/studies/collision_study.cpp) with its false-alarm runs.
#include "lwrctl/firmware/collision.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "lwrctl/sim/collision_study.hpp"
#include "lwrctl/sim/description.hpp"
#include "lwrctl/sim/plant.hpp"
#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim {
namespace {

// An impactor aimed at link 4 at t = 0.05 s (the plant tests' rig, at rest at kRigQ0).
Impactor link4_impactor(const Vec3& direction, double speed) {
  Impactor im;
  im.link = 4;
  im.point = Vec3(0.06, 0, 0.12);
  im.direction = direction;
  im.speed = speed;
  im.time = 0.05;
  im.lead = 0.02;
  return im;
}
const Vec7 kRigQ0 = (Vec7() << 0, 0.5, 0, -1.5, 0, 1.0, 0).finished();

// The sphere is parked far away before its scripted path, then follows the line through
// the moving target point; a plant without impactors reports none.
TEST(Impactor, ParkedThenOnItsPathToTheTarget) {
  const RobotDescription d = load_description(default_description_path());
  PlantOptions o;
  const Impactor im = link4_impactor(Vec3(0.5, 0, -0.866), 1.0);
  o.impactors = {im};
  Plant p(d, o);
  p.reset(kRigQ0, Vec7::Zero());
  EXPECT_LT(p.impactor_position(0).z(), -50.0);
  ASSERT_EQ(p.impacts().size(), 1u);
  EXPECT_LT(p.impacts()[0].first_time, 0.0);
  // Hold the arm with gravity only roughly (it moves a little): the path follows it.
  for (int k = 0; k < 40; ++k) p.step(Vec7::Zero());
  const Pose f = p.frame(4);
  const Vec3 target = f.R * im.point + f.p;
  const double to_go = im.time - p.time();
  const Vec3 expected = target - im.direction.normalized() * (im.radius + im.speed * to_go);
  // Placed before the last step from the target then, moved by one step since.
  EXPECT_LT((p.impactor_position(0) - expected).norm(), 0.01);
  EXPECT_LT(p.impacts()[0].first_time, 0.0);  // not yet in contact
  Plant none(d, PlantOptions{});
  none.reset(kRigQ0, Vec7::Zero());
  none.step(Vec7::Zero());
  EXPECT_TRUE(none.impacts().empty());
  EXPECT_EQ(none.tau_ext_impacts(), Vec7::Zero());
}

// A pushing body (Impactor::push_time): after its first contact it moves on along its
// direction at its speed whatever the contact force, then stays where it is for
// hold_time, then is free; the contact force it keeps up is the plant's.
TEST(Impactor, PushingBodyIsDrivenThenHeld) {
  const RobotDescription d = load_description(default_description_path());
  PlantOptions o;
  Impactor im = link4_impactor(Vec3(-1, 0, 0), 0.2);
  im.push_time = 0.1;
  im.hold_time = 0.1;
  o.impactors = {im};
  Plant p(d, o);
  p.reset(kRigQ0, Vec7::Zero());
  Vec3 at_contact = Vec3::Zero();
  double t_contact = -1, force_in_push = 0;
  Vec3 at_push_end = Vec3::Zero();
  while (p.time() < 0.4) {
    p.step(Vec7::Zero());
    const ImpactTruth& tr = p.impacts()[0];
    if (tr.first_time >= 0 && t_contact < 0) {
      t_contact = tr.first_time;
      at_contact = p.impactor_position(0);
    }
    if (t_contact < 0) continue;
    const double since = p.time() - t_contact;
    const Vec3 pos = p.impactor_position(0);
    if (since > 0.01 && since < 0.1) {
      // Driven: on the line from the contact point, at the speed (placed at the start
      // of each step, then moved by the step's contact impulse: within 1 mm).
      const Vec3 expect = at_contact + im.speed * since * im.direction;
      EXPECT_LT((pos - expect).norm(), 1e-3) << since;
      force_in_push = std::max(force_in_push, tr.force.norm());
    }
    if (since >= 0.1 - 1e-9 && since < 0.1 + 1.5 * p.dt()) at_push_end = pos;
    if (since > 0.11 && since < 0.2) {
      EXPECT_LT((pos - at_push_end).norm(), 1e-3) << since;
    }
  }
  ASSERT_GE(t_contact, 0.0);
  EXPECT_LT(t_contact, im.time + 0.003);  // (the unpowered arm falls towards it)
  std::printf("pushing body: largest contact force while driven %.1f N\n", force_in_push);
  EXPECT_GT(force_in_push, 20.0);  // the arm (no torque) is pushed, not merely touched
}

std::vector<std::vector<double>> read_csv(const std::filesystem::path& f,
                                          std::vector<std::string>& head) {
  std::ifstream in(f);
  std::string line;
  std::getline(in, line);
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) head.push_back(c);
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> r;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) r.push_back(std::strtod(c.c_str(), nullptr));
    rows.push_back(r);
  }
  return rows;
}

// impact_link4.json: a 2 kg sphere at 1 m/s on the forearm at t = 0.4 s. Ground truth:
// the first contact at the scripted time on link 4 near the target point, an impulse
// between the plastic bounds of the momentum m v; the firmware's detection residual
// follows the true -tau_ext (seen through the same first-order filter); the collision is
// detected within 5 ms and isolated on link 4; the slow push afterwards is no collision.
TEST(Impactor, GroundTruthAndDetectionOnImpactLink4) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "lwrctl_collision_test";
  std::filesystem::create_directories(dir);
  const nlohmann::json f = trace_impact_scenario(scenario_path("impact_link4"), dir / "trace.csv");
  std::printf("%s\n", f.dump().c_str());
  ASSERT_TRUE(f["contact"].get<bool>());
  EXPECT_NEAR(f["first_contact"].get<double>(), 0.4, 0.002);
  EXPECT_EQ(f["true_link"].get<int>(), 4);
  EXPECT_EQ(f["links_touched"].get<int>(), 1 << 3);
  const double mv = 2.0 * 1.0;
  EXPECT_GT(f["impulse"].get<double>(), 0.3 * mv);
  EXPECT_LT(f["impulse"].get<double>(), 2.0 * mv);
  EXPECT_GT(f["contact_time"].get<double>(), 0.005);  // a soft contact, not one step
  ASSERT_TRUE(f["detected"].get<bool>());
  EXPECT_LE(f["delay_ms"].get<double>(), 5.0);
  EXPECT_EQ(f["detect_link"].get<int>(), 4);
  // The pose and the push are in the arm's plane: joints 2, 4 and 6 alone see it, and
  // link 5's hypothesis fits as well (the stated ambiguity).
  EXPECT_TRUE(f["peak_link"].get<int>() == 4 || f["peak_ambiguous_link"].get<int>() == 4);
  EXPECT_TRUE(f["peak_fitted"].get<bool>());
  EXPECT_EQ(f["alarms_before_contact"].get<int>(), 0);
  EXPECT_TRUE(f["reacted"].get<bool>());
  std::vector<std::string> head;
  const auto rows = read_csv(dir / "trace.csv", head);
  auto col = [&](const std::string& n) {
    for (std::size_t i = 0; i < head.size(); ++i)
      if (head[i] == n) return i;
    ADD_FAILURE() << n;
    return std::size_t{0};
  };
  double worst = 0, peak = 0;
  for (const auto& r : rows) {
    const double t = r[col("t")];
    if (t < 0.35 || t > 0.6) continue;
    for (int j = 1; j <= 4; ++j) {
      const std::string s = std::to_string(j);
      peak = std::max(peak, std::abs(r[col("rt" + s)]));
      worst = std::max(worst, std::abs(r[col("r" + s)] - r[col("rt" + s)]));
    }
  }
  std::printf("detection residual vs true -tau_ext (filtered): worst %.3g N m of a peak %.3g\n",
              worst, peak);
  EXPECT_GT(peak, 5.0);
  EXPECT_LT(worst, 0.2 * peak);
  // The push A (1.0-1.8 s) is never a collision.
  long push_collision = 0, push_contact = 0;
  for (const auto& r : rows) {
    const double t = r[col("t")];
    if (t < 1.0 || t > 1.9) continue;
    push_collision += r[col("class")] == 2;
    push_contact += r[col("class")] == 1;
  }
  EXPECT_EQ(push_collision, 0);
  std::printf("push A: %ld contact-class cycles\n", push_contact);
}

// The firmware's contact hypotheses (CollisionConfig::shapes) are the plant's collision
// shapes, link by link, in the DH frames.
TEST(Impactor, FirmwareContactShapesAreThePlants) {
  const Plant plant(load_description(default_description_path()), PlantOptions{});
  const firmware::CollisionConfig cc{};
  for (int l = 1; l <= kJoints; ++l) {
    const Plant::LinkShape& p = plant.link_shape(l);
    const firmware::ContactShape& f = cc.shapes[static_cast<std::size_t>(l - 1)];
    EXPECT_LT((p.center - f.center).norm(), 1e-9) << l;
    EXPECT_LT(p.axis.cross(f.axis).norm(), 1e-9) << l;
    EXPECT_NEAR(p.half_length, f.half_length, 1e-9) << l;
    EXPECT_NEAR(p.radius, f.radius, 1e-9) << l;
  }
}

// A small seeded study: every impact with a first contact on links 2-7 detected, within
// 10 ms (link 1, in the study since issue 19, is a column about joint 1's axis: a radial
// force on it puts no torque on any joint, and only its tangential part is seen), and
// every impact whose true torque through the detection's filters exceeds 1.5 x the levels
// within 5 ms of that (unless the controller is in the safe hold by then); the link
// right or the isolation rule's answer on the true torque in at least 80 % at the
// detection, right or the stated ambiguous alternative in 80 % at the peak; no alarm
// before a contact; and no collision-class alarm in any false-alarm run (the cases with
// their pushes, +-10 % masses, friction, fast motion); pushing bodies on links 2-7 detected, their
// peak force lowered and their time above 20 N cut to under a third by either reaction.
TEST(CollisionStudy, SmallSeededStudyAndFalseAlarms) {
  StudyOptions o;
  o.count = 12;
  o.pushes = 6;
  o.seed = 5;
  o.progress = false;
  const StudyResult r = run_collision_study(o);
  std::printf("%s", r.table.c_str());
  const auto& a = r.json["aggregate"];
  const long n = a["with_contact"].get<long>();
  EXPECT_GE(n, 10);
  long distal = 0, distal_pushes = 0, distal_pushes_detected = 0;
  for (const auto& im : r.json["impacts"]) {
    const auto& f = im["reflex"];
    if (!f["contact"].get<bool>() || f["true_link"].get<int>() < 2) continue;
    if (im.value("kind", "") == "push") {
      ++distal_pushes;
      distal_pushes_detected += f["detected"].get<bool>();
      continue;
    }
    ++distal;
    ASSERT_TRUE(f["detected"].get<bool>()) << im.dump();
    EXPECT_LE(f["delay_ms"].get<double>(), 10.0) << im.dump();
  }
  EXPECT_GE(distal, 8);
  EXPECT_GT(a["seen"].get<long>(), 0);
  EXPECT_EQ(a["seen_within_5ms"].get<long>(), a["seen"].get<long>());
  EXPECT_GE(static_cast<double>(a["isolated_right_or_rule_at_detection"].get<long>()),
            0.8 * static_cast<double>(n));
  // At the force's peak (the fit): right, or the stated ambiguous alternative.
  EXPECT_GE(static_cast<double>(a["isolated_right_or_ambiguous_by_fit"].get<long>()),
            0.8 * static_cast<double>(a["isolated_by_fit"].get<long>()));
  EXPECT_EQ(a["runs_with_alarm_before_contact"].get<long>(), 0);
  EXPECT_EQ(a["false_alarm_cycles"].get<long>(), 0);
  // Pushing bodies: detected; a reaction lowers the peak force (the first contact's peak
  // comes before any reaction can act) and cuts the time above 20 N to under a third.
  const auto& pu = a["pushes"];
  EXPECT_GE(distal_pushes, 4);
  EXPECT_EQ(distal_pushes_detected, distal_pushes);
  EXPECT_GT(pu["peak_ratio_median_reflex"].get<double>(), 1.0);
  EXPECT_GT(pu["peak_ratio_median_stop"].get<double>(), 1.0);
  const double t_none = pu["over20_ms_median_no_reaction"].get<double>();
  EXPECT_LT(3.0 * pu["over20_ms_median_reflex"].get<double>(), t_none);
  EXPECT_LT(3.0 * pu["over20_ms_median_stop"].get<double>(), t_none);
}

}  // namespace
}  // namespace lwrctl::sim
