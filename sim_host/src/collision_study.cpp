// The randomized collision study of issue 12 (collision_study.hpp, docs/collisions.md).
#include "lwrctl/sim/collision_study.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <numbers>
#include <random>
#include <sstream>
#include <vector>

#include "closed_loop.hpp"
#include "ground_truth.hpp"
#include "lwrctl/firmware/collision.hpp"
#include "output.hpp"
#include "replay.hpp"
#include "setup.hpp"

namespace lwrctl::sim {
namespace {

namespace fw = lwrctl::firmware;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// First-order filter with the detection observer's discrete pole (trapezoid, observer.hpp):
// the ground truth seen through the same dynamics as r_det, for a like-for-like comparison.
struct TruthFilter {
  double pole = 0, gain = 0;
  Vec7 tau = Vec7::Zero();
  Vec3 force = Vec3::Zero();
  explicit TruthFilter(double K, double dt)
      : pole((1 - 0.5 * K * dt) / (1 + 0.5 * K * dt)), gain(1 - pole) {}
  void update(const Vec7& r_true, const Vec3& f) {
    tau = pole * tau + gain * r_true;
    force = pole * force + gain * f;
  }
};

// What one run yields (the study's per-impact record).
struct RunFigures {
  // ground truth
  bool contact = false;
  double first_contact = -1;  // s
  int true_link = 0;
  int links_touched = 0;
  double peak_force = 0;      // N
  double contact_time = 0;    // s in contact (sum of contact steps)
  double impulse = 0;         // N s
  double torque_peak = 0;     // N m, largest true |tau_ext,j| of the impact over the joints
  double over20_time = 0;     // s with a contact force above 20 N
  // the pipeline
  long collision_cycles = 0, contact_cycles = 0;
  long alarms_before_contact = 0;  // collision-class cycles before the first contact
  double detect_time = -1;
  int detect_link = 0;        // the link reported at the detection (the rule: no fit yet)
  // The fit nearest the force's peak (see on_step): link, stated alternative, the age of
  // the torque it explains and the time from the detection to its report.
  int peak_link = 0;
  int peak_ambiguous = 0;
  bool peak_fitted = false;
  double fit_age = -1, fit_latency = -1;  // s
  int rule_link_on_truth = 0;  // the isolation rule applied to the (filtered) true torque
  double force_error = -1;     // |F_hat - F_true| / |F_true| at the filtered truth's peak
  double point_error = -1;     // m
  double filtered_peak = 0;
  double t_filtered_peak = -1;
  bool reacted = false;
  double max_speed = 0;       // rad/s, largest joint speed seen
  // Cycles in which the true accidental torque (GroundTruth: pushes, contacts on the
  // links, the tool's force off the force-task axes), seen through the detection's own
  // filters (K_det, then the high pass at w_c), crosses this cycle's collision levels.
  long truth_collision_cycles = 0;
  // Collision-class cycles before any impactor contact and without a crossing of the
  // true accidental torque in the 50 ms up to them: false alarms.
  long false_alarm_cycles = 0;
  double link_contact_peak = 0;  // N m, largest |tau| of contacts on links 1-7 (not the tool)
};

class StudySink final : public StepSink {
 public:
  StudySink(const fw::CollisionConfig& cc, double dt, std::ostream* csv, GroundTruth& truth)
      : cc_(cc), filt_(cc.detection_gain, dt), csv_(csv), all_(cc.detection_gain, dt),
        truth_(truth), low_gain_(cc.impact_corner * dt / (1.0 + cc.impact_corner * dt)) {}
  bool on_step(long /*k*/, double t, const Measurement& m, const ControllerReply& out,
               const Plant& plant) override {
    const fw::CollisionReport& c = out.collision;
    const bool has_imp = !plant.impacts().empty();
    const ImpactTruth* tr = has_imp ? &plant.impacts()[0] : nullptr;
    const bool contacted_before = f_.contact;  // before this cycle's step
    f_.max_speed = std::max(f_.max_speed, m.qd.cwiseAbs().maxCoeff());
    {
      // The levels of this cycle's report against the truth up to t (as filt_ below).
      const Vec7 hp = all_.tau - all_low_;
      bool over = false;
      for (int j = 0; j < 7; ++j)
        over = over || std::abs(hp(j)) > c.impact_level(j) ||
               std::abs(all_.tau(j)) > c.upper_level(j);
      if (over && c.impact_level.norm() > 0) {  // (no levels: the pipeline is off)
        ++f_.truth_collision_cycles;
        last_over_ = t;
      }
      if (c.contact_class == fw::ContactClass::kCollision && !contacted_before &&
          !(last_over_ >= 0 && t - last_over_ <= 0.05))
        ++f_.false_alarm_cycles;
      all_.update(-truth_.update(plant).tau_ext, Vec3::Zero());
      all_low_ += low_gain_ * (all_.tau - all_low_);
    }
    f_.link_contact_peak =
        std::max(f_.link_contact_peak, plant.tau_other_contacts().cwiseAbs().maxCoeff());
    if (c.contact_class == fw::ContactClass::kCollision) {
      ++f_.collision_cycles;
      if (!contacted_before) ++f_.alarms_before_contact;
    } else if (c.contact_class == fw::ContactClass::kContact) {
      ++f_.contact_cycles;
    }
    if (c.reacting) f_.reacted = true;
    // The controller's report at cycle k is on the measurement at t, i.e. the truth of
    // the steps up to t: filt_ before this step's update.
    if (contacted_before && f_.detect_time < 0 && c.contact_class == fw::ContactClass::kCollision) {
      f_.detect_time = t;
      f_.detect_link = c.link;
      f_.rule_link_on_truth = fw::isolate_link(filt_.tau, cc_.isolation_level, cc_.isolation_fraction);
    }
    // The truth up to t, for the fits: each explains the collision torque of fit_age
    // ago, so it is compared with the truth of then.
    hist_force_.push_back(filt_.force);
    hist_point_.push_back(last_point_);
    if (contacted_before && filt_.force.norm() > f_.filtered_peak && t - f_.first_contact < 0.1) {
      f_.filtered_peak = filt_.force.norm();
      f_.t_filtered_peak = t;
    }
    // Isolation and identification: of the fits reported within 0.1 s of the first
    // contact, the one whose torque is from the instant nearest the force's peak (the
    // largest filtered true force then).
    if (contacted_before && f_.detect_time >= 0 && c.fitted && t - f_.first_contact < 0.1) {
      const auto back = static_cast<std::size_t>(std::lround(c.fit_age / plant.dt()));
      const std::size_t now = hist_force_.size() - 1;
      if (back <= now) {
        const Vec3& F = hist_force_[now - back];
        if (F.norm() > fit_truth_force_ && F.norm() > 0.0) {
          fit_truth_force_ = F.norm();
          f_.force_error = (c.force - F).norm() / F.norm();
          f_.point_error = (c.point - hist_point_[now - back]).norm();
          f_.peak_link = c.link;
          f_.peak_ambiguous = c.ambiguous_link;
          f_.peak_fitted = true;
          f_.fit_age = c.fit_age;
          f_.fit_latency = t - f_.detect_time;
        }
      }
    }
    if (csv_) {
      std::ostream& o = *csv_;
      o << t << ',' << static_cast<int>(c.contact_class) << ',' << (c.impact ? 1 : 0) << ','
        << (c.reacting ? 1 : 0) << ',' << static_cast<int>(out.mode) << ','
        << static_cast<int>(c.link) << ',' << c.force.norm();
      auto v7 = [&](const Vec7& v) {
        for (int j = 0; j < 7; ++j) o << ',' << v(j);
      };
      v7(c.residual);
      v7(c.impact_residual);
      v7(c.lower_level);
      v7(c.upper_level);
      v7(c.impact_level);
      v7(filt_.tau);
      o << ',' << (tr && tr->contact ? 1 : 0) << ',' << (tr ? tr->link : 0) << ','
        << (tr ? tr->force.norm() : 0.0) << ',' << filt_.force.norm() << '\n';
    }
    // This cycle's step (t -> t + dt).
    if (tr) {
      filt_.update(-plant.tau_ext_impacts(), tr->force);
      f_.torque_peak = std::max(f_.torque_peak, plant.tau_ext_impacts().cwiseAbs().maxCoeff());
      if (tr->contact) {
        last_point_ = tr->point;
        f_.contact_time += plant.dt();
        if (tr->force.norm() > 20.0) f_.over20_time += plant.dt();
      }
      if (f_.first_contact < 0 && tr->first_time >= 0) {
        f_.contact = true;
        // The start of the first step with a contact (the contact began within it): the
        // delay counts from there, so it includes up to one period before the contact.
        f_.first_contact = tr->first_time - plant.dt();
        f_.true_link = tr->first_link;
      }
      f_.peak_force = tr->peak_force;
      f_.impulse = tr->impulse.norm();
      f_.links_touched = tr->links_touched;
    }
    return true;
  }
  [[nodiscard]] const RunFigures& figures() const { return f_; }

 private:
  fw::CollisionConfig cc_;
  TruthFilter filt_;
  std::ostream* csv_;
  RunFigures f_;
  Vec3 last_point_ = Vec3::Zero();
  double last_over_ = -1, fit_truth_force_ = 0;
  std::vector<Vec3> hist_force_, hist_point_;
  TruthFilter all_;  // the whole accidental torque through K_det
  Vec7 all_low_ = Vec7::Zero();
  GroundTruth& truth_;
  double low_gain_;
};

json to_json(const RunFigures& f) {
  return {{"contact", f.contact},
          {"first_contact", f.first_contact},
          {"true_link", f.true_link},
          {"links_touched", f.links_touched},
          {"peak_force", f.peak_force},
          {"contact_time", f.contact_time},
          {"impulse", f.impulse},
          {"torque_peak", f.torque_peak},
          {"over20_ms", 1e3 * f.over20_time},
          {"collision_cycles", f.collision_cycles},
          {"contact_cycles", f.contact_cycles},
          {"alarms_before_contact", f.alarms_before_contact},
          {"detected", f.detect_time >= 0},
          {"delay_ms", f.detect_time >= 0 ? json(1e3 * (f.detect_time - f.first_contact)) : json()},
          {"detect_link", f.detect_link},
          {"peak_link", f.peak_link},
          {"peak_ambiguous_link", f.peak_ambiguous},
          {"peak_fitted", f.peak_fitted},
          {"fit_age_ms", 1e3 * f.fit_age},
          {"fit_latency_ms", 1e3 * f.fit_latency},
          {"rule_link_on_truth", f.rule_link_on_truth},
          {"force_error", f.force_error >= 0 ? json(f.force_error) : json()},
          {"point_error", f.point_error >= 0 ? json(f.point_error) : json()},
          {"filtered_peak", f.filtered_peak},
          {"reacted", f.reacted},
          {"max_speed", f.max_speed},
          {"truth_collision_cycles", f.truth_collision_cycles},
          {"false_alarm_cycles", f.false_alarm_cycles}};
}

const char* kCsvHeader =
    "t,class,impact,reacting,mode,link,force_hat,"
    "r1,r2,r3,r4,r5,r6,r7,hp1,hp2,hp3,hp4,hp5,hp6,hp7,"
    "lo1,lo2,lo3,lo4,lo5,lo6,lo7,up1,up2,up3,up4,up5,up6,up7,"
    "im1,im2,im3,im4,im5,im6,im7,rt1,rt2,rt3,rt4,rt5,rt6,rt7,"
    "truth_contact,truth_link,truth_force,truth_force_filtered\n";

// The study's sink, then the replay's recorder (issue 22) on the same cycle's truth.
class ReplayTee final : public StepSink {
 public:
  ReplayTee(StepSink& inner, ReplayRecorder& rec, const GroundTruth& truth)
      : inner_(inner), rec_(rec), truth_(truth) {}
  bool on_step(long k, double t, const Measurement& m, const ControllerReply& out,
               const Plant& plant) override {
    const bool go_on = inner_.on_step(k, t, m, out, plant);  // updates truth_
    rec_.on_step(k, t, m, out, truth_.last(), plant);
    return go_on;
  }

 private:
  StepSink& inner_;
  ReplayRecorder& rec_;
  const GroundTruth& truth_;
};

// One closed-loop run of `sc` (its plant options, impactors and collision settings);
// with replay_file also its replay (a run the study keeps, next to its CSV).
RunFigures run_one(const Scenario& sc, std::ostream* csv, const std::filesystem::path& replay_file = {}) {
  RunOptions ro;
  ro.plots = false;
  ro.progress = false;
  const RunPlan plan = plan_run(sc, ro);
  const RobotDescription desc = load_robot(sc);
  const PlantOptions po = plant_options(sc, desc, plan.dt);
  Plant plant(desc, po);
  plant.reset(sc.q0, sc.qd0);
  plant.set_pushes(sc.pushes);
  ControllerSetup ctl = make_controller(sc, ro, plan.dt);
  const Measurement first = plant.measure();
  start_controller(sc, *ctl.transport, first, plan.dt);
  fw::CollisionConfig cc{};  // the levels the controller runs with (setup.cpp: defaults)
  GroundTruth truth(desc, ctl.layout);
  StudySink sink(cc, plan.dt, csv, truth);
  if (replay_file.empty()) {
    run_closed_loop(plant, *ctl.transport, first, plan.dt, plan.steps, sink);
  } else {
    ReplayRecorder rec(sc, truth.layout(), plant, po, plan.duration, plan.dt);
    ReplayTee tee(sink, rec, truth);
    run_closed_loop(plant, *ctl.transport, first, plan.dt, plan.steps, tee);
    rec.write_html(replay_file.parent_path(), sc.name + " (collision study)", replay_file.filename().string());
  }
  return sink.figures();
}

// Motion during the case: the position tasks' targets stepped by up to +-`reach` m per
// axis from their q0 values and the null-space target by up to +-`joints` rad, so the
// paper's gains (kp 625, kd 50) move the arm from rest (speeds ~0.3-1 m/s at the tip).
// (Not a start with qd0 != 0: the runner's first cycle repeats the start measurement,
// and the velocity plausibility check then sees a glitch.)
void add_motion(Scenario& sc, const RobotDescription& desc, std::mt19937_64& rng, double reach,
                double joints) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto T0 = dh_forward(desc, sc.q0);
  const Vec3 tip = T0[7].block<3, 3>(0, 0) * desc.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
  const Vec3 wrist = T0[5].block<3, 1>(0, 3);
  for (TaskScenario& t : sc.tasks) {
    if (t.kind != "position") continue;
    t.hold = false;
    t.x_d = (t.point == "wrist" ? wrist : tip) + reach * Vec3(u(rng), u(rng), u(rng));
  }
  Vec7 qd = sc.null_q_d.value_or(sc.q0);
  for (int j = 0; j < kJoints; ++j) qd(j) += joints * u(rng);
  sc.null_q_d = qd;
}

// A random impactor of the study: link 2..7 (see docs: link 1), speed in [lo, hi] m/s,
// 0.5-5 kg, at 0.15-0.35 s, on a random point of the link's surface, its direction into
// the surface (world, at q0) tilted by up to 30 degrees.
Impactor random_impactor(std::mt19937_64& rng, const std::vector<Plant::LinkShape>& shapes,
                         const RobotDescription& desc, const Vec7& q0, double lo, double hi) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Impactor im;
  im.link = 2 + static_cast<int>(u(rng) * 6.0);  // links 2..7 (see docs: link 1)
  im.link = std::min(im.link, 7);
  im.speed = lo + (hi - lo) * u(rng);
  im.mass = 0.5 + 4.5 * u(rng);
  im.radius = 0.04;
  im.time = 0.15 + 0.2 * u(rng);
  im.lead = 0.03;
  const Plant::LinkShape& sh = shapes[static_cast<std::size_t>(im.link - 1)];
  Vec3 n;
  if (sh.half_length > 0) {
    const Vec3 a = sh.axis.normalized(), b1 = a.unitOrthogonal(), b2 = a.cross(b1);
    const double phi = 2 * std::numbers::pi * u(rng);
    n = std::cos(phi) * b1 + std::sin(phi) * b2;
    im.point = sh.center + a * (0.8 * (2 * u(rng) - 1) * sh.half_length) + sh.radius * n;
  } else {  // the tool sphere
    const double z = 2 * u(rng) - 1, phi = 2 * std::numbers::pi * u(rng);
    n = Vec3(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
    im.point = sh.center + sh.radius * n;
  }
  // Direction: into the surface (world, at q0), tilted by up to 30 degrees.
  const auto T0 = dh_forward(desc, q0);
  const Mat3 R = T0[static_cast<std::size_t>(im.link)].block<3, 3>(0, 0);
  const Vec3 inward = -(R * n);
  const Vec3 p1 = inward.unitOrthogonal(), p2 = inward.cross(p1);
  const double tilt = (std::numbers::pi / 6) * std::sqrt(u(rng)), psi = 2 * std::numbers::pi * u(rng);
  im.direction = std::cos(tilt) * inward + std::sin(tilt) * (std::cos(psi) * p1 + std::sin(psi) * p2);
  return im;
}

// Run i of the study: Case (i mod 3) without its pushes, for opt.window s, with the
// seeded motion and one random impactor at lo-hi m/s (stream offset: impacts 0, pushing
// bodies 500000); the collision pipeline on, the section 5.4 fallback off ("without any
// reaction" means none of either).
Scenario study_run(const std::array<Scenario, 3>& base, const RobotDescription& desc,
                   const std::vector<Plant::LinkShape>& shapes, const StudyOptions& opt, int i,
                   std::uint64_t offset, double lo, double hi) {
  std::mt19937_64 rng(opt.seed * std::uint64_t{1000003} + offset + static_cast<std::uint64_t>(i));
  Scenario sc = base[static_cast<std::size_t>(i % 3)];
  sc.duration = opt.window;
  sc.pushes.clear();
  sc.intervals.clear();
  add_motion(sc, desc, rng, 0.05, 0.3);
  sc.plant.impactors = {random_impactor(rng, shapes, desc, sc.q0, lo, hi)};
  sc.collision.enabled = true;
  sc.fallback_enabled = false;
  return sc;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double maximum(const std::vector<double>& v) {
  return v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end());
}
std::string pct(long a, long b) {
  if (b == 0) return "n/a";
  char s[64];
  std::snprintf(s, sizeof s, "%.1f %% (%ld/%ld)", 100.0 * static_cast<double>(a) / static_cast<double>(b), a, b);
  return s;
}
std::string num(double v, const char* fmt = "%.3g") {
  if (!std::isfinite(v)) return "n/a";
  char s[64];
  std::snprintf(s, sizeof s, fmt, v);
  return s;
}

}  // namespace

json trace_impact_scenario(const std::filesystem::path& scenario, const std::filesystem::path& csv) {
  const Scenario sc = load_scenario(scenario);
  // The bounds of `run` (RunLimits): every cycle is a row here.
  const RunLimits limits{};
  const auto steps = static_cast<long long>(std::llround(sc.duration / sc.dt));
  if (steps > limits.max_steps)
    throw ScenarioError(scenario.string() + ": field 'duration': " + num_text(sc.duration) +
                        " s is " + std::to_string(steps) + " cycles, more than the trace's bound of " +
                        std::to_string(limits.max_steps));
  const auto columns = static_cast<std::uintmax_t>(std::count(kCsvHeader, kCsvHeader + std::strlen(kCsvHeader), ',') + 1);
  const std::uintmax_t bytes = static_cast<std::uintmax_t>(steps) * (columns * 18 + 1);
  if (bytes > limits.max_csv_bytes)
    throw ScenarioError(scenario.string() + ": field 'duration': the trace would be about " +
                        std::to_string(bytes >> 20) + " MiB, more than its bound of " +
                        std::to_string(limits.max_csv_bytes >> 20) + " MiB");
  std::ofstream o(csv);
  if (!o) throw OutputError("cannot write " + csv.string());
  o << kCsvHeader;
  o.precision(9);
  const RunFigures f = run_one(sc, &o, csv.parent_path() / "replay.html");
  o.flush();
  if (!o) throw OutputError("cannot write " + csv.string());
  return to_json(f);
}

StudyResult run_collision_study(const StudyOptions& opt) {
  if (opt.count < 0 || opt.count > 100000) throw std::invalid_argument("--count: 0 to 100000");
  if (opt.pushes < 0 || opt.pushes > 100000) throw std::invalid_argument("--pushes: 0 to 100000");
  if (opt.trace_index >= opt.count)
    throw std::invalid_argument("--trace-index: " + std::to_string(opt.trace_index) +
                                " is not one of the study's impacts (0 to --count - 1 = " +
                                std::to_string(opt.count - 1) + ")");
  if (opt.trace_index >= 0 && opt.out_dir.empty())
    throw std::invalid_argument("--trace-index needs an output folder");
  const auto t0 = Clock::now();
  const std::array<std::string, 3> cases = {"case1", "case2", "case3"};
  std::array<Scenario, 3> base;
  for (std::size_t i = 0; i < 3; ++i) {
    base[i] = load_scenario(scenario_path(cases[i]));
    // The study's plant has exact sensors, and the controller is told so (sensing.hpp): its
    // plausibility gates are then as tight as they get.
    base[i].sensing.encoder_counts_per_rev = 0;
    base[i].sensing.q_noise = 0;
    base[i].sensing.qd_noise = 0;
  }
  const RobotDescription desc = load_robot(base[0]);
  std::vector<Plant::LinkShape> shapes;
  {
    const Plant probe(desc, PlantOptions{});
    for (int l = 1; l <= kJoints; ++l) shapes.push_back(probe.link_shape(l));
  }
  json impacts = json::array();
  struct Pair {
    RunFigures reflex, none;
    int link;
    double speed, mass;
  };
  std::vector<Pair> pairs;
  for (int i = 0; i < opt.count; ++i) {
    Scenario sc = study_run(base, desc, shapes, opt, i, 0, 0.2, 1.5);
    const Impactor& im = sc.plant.impactors[0];
    Pair pr{};
    pr.link = im.link;
    pr.speed = im.speed;
    pr.mass = im.mass;
    sc.collision.reaction = "reflex";
    pr.reflex = run_one(sc, nullptr);
    sc.collision.reaction = "continue";
    if (i == opt.trace_index && !opt.out_dir.empty()) {
      make_output_dir(opt.out_dir);
      const std::filesystem::path csv = opt.out_dir / ("impact_" + std::to_string(i) + ".csv");
      std::ofstream o(csv);
      o << kCsvHeader;
      o.precision(9);
      pr.none = run_one(sc, &o, opt.out_dir / ("impact_" + std::to_string(i) + ".replay.html"));
      if (!o) throw OutputError("cannot write " + csv.string());
    } else {
      pr.none = run_one(sc, nullptr);
    }
    json rec = {{"index", i},
                {"case", cases[static_cast<std::size_t>(i % 3)]},
                {"aimed_link", im.link},
                {"speed", im.speed},
                {"mass", im.mass},
                {"impact_time", im.time},
                {"point", {im.point.x(), im.point.y(), im.point.z()}},
                {"direction", {im.direction.x(), im.direction.y(), im.direction.z()}},
                {"reflex", to_json(pr.reflex)},
                {"no_reaction", to_json(pr.none)}};
    impacts.push_back(rec);
    pairs.push_back(pr);
    if (opt.progress && (i + 1) % 10 == 0)
      std::fprintf(stderr, "\r  collisions: %d / %d impacts", i + 1, opt.count);
  }
  if (opt.progress && opt.count >= 10) std::fprintf(stderr, "\n");

  // Pushing bodies (Impactor::push_time): driven on for 0.15 s after the contact, then
  // held for 0.3 s: where a reaction matters. Each run with the reflex, the stop and no
  // reaction.
  struct PushRuns {
    RunFigures reflex, stop, none;
  };
  std::vector<PushRuns> push_runs;
  for (int i = 0; i < opt.pushes; ++i) {
    Scenario sc = study_run(base, desc, shapes, opt, i, 500000, 0.05, 0.25);
    Impactor& im = sc.plant.impactors[0];
    im.push_time = 0.15;
    im.hold_time = 0.3;
    PushRuns pr;
    sc.collision.reaction = "reflex";
    pr.reflex = run_one(sc, nullptr);
    sc.collision.reaction = "stop";
    pr.stop = run_one(sc, nullptr);
    sc.collision.reaction = "continue";
    pr.none = run_one(sc, nullptr);
    impacts.push_back({{"index", i},
                       {"kind", "push"},
                       {"case", cases[static_cast<std::size_t>(i % 3)]},
                       {"aimed_link", im.link},
                       {"speed", im.speed},
                       {"impact_time", im.time},
                       {"reflex", to_json(pr.reflex)},
                       {"stop", to_json(pr.stop)},
                       {"no_reaction", to_json(pr.none)}});
    push_runs.push_back(pr);
  }

  // Aggregates. Detection and isolation on the reflex runs (identical to the runs without
  // reaction until the detection); the 20 N class by the peak force without reaction.
  long n_contact = 0, n_det = 0, n20 = 0, n20_det = 0, n20_5ms = 0, n_iso = 0, n_iso_rule = 0,
       n_pre = 0, n_pre_false = 0, n_none_det = 0, n_peak = 0, n_peak_ok = 0, n_peak_amb = 0;
  std::vector<double> delay, delay20, ferr, ferr4, perr, peak_r, peak_n, dur_r, dur_n, ratio_peak;
  double missed20_torque = 0;
  std::vector<double> fit_latency;  // ms from the detection to the fit used
  json push_agg = json::object();  // the largest true joint torque among the 20 N impacts missed
  std::array<long, 8> link_n{}, link_ok{};
  for (const Pair& p : pairs) {
    const RunFigures& r = p.reflex;
    if (r.alarms_before_contact > 0 || p.none.alarms_before_contact > 0) ++n_pre;
    if (r.false_alarm_cycles > 0 || p.none.false_alarm_cycles > 0) ++n_pre_false;
    if (!r.contact) continue;
    ++n_contact;
    const bool det = r.detect_time >= 0;
    if (p.none.detect_time >= 0) ++n_none_det;
    const double d = det ? 1e3 * (r.detect_time - r.first_contact) : 0;
    if (det) {
      ++n_det;
      delay.push_back(d);
      const std::size_t tl = static_cast<std::size_t>(r.true_link);
      if (r.detect_link == r.true_link) ++n_iso;
      if (r.detect_link == r.true_link || r.detect_link == r.rule_link_on_truth) ++n_iso_rule;
      if (r.peak_link > 0) {
        ++n_peak;
        ++link_n[tl];
        if (r.peak_link == r.true_link) {
          ++n_peak_ok;
          ++link_ok[tl];
        }
        if (r.peak_link == r.true_link || r.peak_ambiguous == r.true_link) ++n_peak_amb;
        if (r.fit_latency >= 0) fit_latency.push_back(1e3 * r.fit_latency);
      }
      if (r.force_error >= 0) {
        ferr.push_back(r.force_error);
        if (r.true_link >= 4) ferr4.push_back(r.force_error);
        perr.push_back(r.point_error);
      }
    }
    if (p.none.peak_force >= 20.0) {
      ++n20;
      if (det) {
        ++n20_det;
        delay20.push_back(d);
        if (d <= 5.0 + 1e-9) ++n20_5ms;
      }
      if (!det || d > 5.0 + 1e-9) missed20_torque = std::max(missed20_torque, p.none.torque_peak);
    }
    if (p.none.contact) {
      peak_r.push_back(r.peak_force);
      peak_n.push_back(p.none.peak_force);
      dur_r.push_back(1e3 * r.contact_time);
      dur_n.push_back(1e3 * p.none.contact_time);
      if (r.peak_force > 0) ratio_peak.push_back(p.none.peak_force / r.peak_force);
    }
  }
  std::ostringstream t;
  t << "| figure | value |\n|---|---|\n";
  t << "| impacts run (reflex and no reaction each) | " << pairs.size() << " |\n";
  t << "| impacts with a contact | " << n_contact << " |\n";
  t << "| detected (collision class) | " << pct(n_det, n_contact) << " |\n";
  t << "| detection delay, median / max | " << num(median(delay)) << " / " << num(maximum(delay))
    << " ms |\n";
  t << "| impacts reaching 20 N (no reaction) | " << n20 << " |\n";
  t << "| ... detected | " << pct(n20_det, n20) << " |\n";
  t << "| ... detected within 5 ms | " << pct(n20_5ms, n20) << " |\n";
  t << "| ... delay median / max | " << num(median(delay20)) << " / " << num(maximum(delay20))
    << " ms |\n";
  t << "| ... not within 5 ms: their largest true joint torque | " << num(missed20_torque, "%.2f")
    << " N m |\n";
  t << "| isolation by the fit (of detected) | " << pct(n_peak, n_det) << " fitted |\n";
  t << "| ... right link | " << pct(n_peak_ok, n_peak) << " |\n";
  t << "| ... right link or the stated ambiguous alternative | " << pct(n_peak_amb, n_peak)
    << " |\n";
  t << "| ... the fit's report after the detection, median / max | "
    << num(median(fit_latency)) << " / " << num(maximum(fit_latency)) << " ms |\n";
  t << "| isolation at the detection (the rule, before the fit): right link | "
    << pct(n_iso, n_det) << " |\n";
  t << "| ... right link or the rule's answer on the true torque | " << pct(n_iso_rule, n_det)
    << " |\n";
  std::string per_link;
  for (int l = 1; l <= 7; ++l)
    if (link_n[static_cast<std::size_t>(l)] > 0)
      per_link += (per_link.empty() ? "" : ", ") + std::to_string(l) + ": " +
                  std::to_string(link_ok[static_cast<std::size_t>(l)]) + "/" +
                  std::to_string(link_n[static_cast<std::size_t>(l)]);
  t << "| isolation by the fit per true link | " << per_link << " |\n";
  t << "| force identification error, median (all / links 4-7) | " << num(median(ferr), "%.2f")
    << " / " << num(median(ferr4), "%.2f") << " |\n";
  t << "| contact point error, median | " << num(1e3 * median(perr), "%.0f") << " mm |\n";
  t << "| peak contact force, median: reflex / no reaction | " << num(median(peak_r), "%.1f")
    << " / " << num(median(peak_n), "%.1f") << " N |\n";
  t << "| peak force ratio no reaction / reflex, median | " << num(median(ratio_peak), "%.2f")
    << " |\n";
  t << "| time in contact, median: reflex / no reaction | " << num(median(dur_r), "%.0f") << " / "
    << num(median(dur_n), "%.0f") << " ms |\n";
  t << "| runs with a collision alarm before the first contact | " << n_pre << " |\n";
  t << "| ... not explained by a true contact (a link on the platform) | " << n_pre_false
    << " |\n";

  if (!push_runs.empty()) {
    std::vector<double> pk_r, pk_s, pk_n, t20_r, t20_s, t20_n, ratio_r, ratio_s;
    long det = 0, contact = 0;
    for (const PushRuns& p : push_runs) {
      if (!p.none.contact) continue;
      ++contact;
      det += p.reflex.detect_time >= 0;
      pk_r.push_back(p.reflex.peak_force);
      pk_s.push_back(p.stop.peak_force);
      pk_n.push_back(p.none.peak_force);
      t20_r.push_back(1e3 * p.reflex.over20_time);
      t20_s.push_back(1e3 * p.stop.over20_time);
      t20_n.push_back(1e3 * p.none.over20_time);
      if (p.reflex.peak_force > 0) ratio_r.push_back(p.none.peak_force / p.reflex.peak_force);
      if (p.stop.peak_force > 0) ratio_s.push_back(p.none.peak_force / p.stop.peak_force);
    }
    t << "\n| pushing bodies (0.05-0.25 m/s, driven 0.15 s, held 0.3 s) | value |\n|---|---|\n";
    t << "| pushes with a contact | " << contact << " |\n";
    t << "| detected (collision class) | " << pct(det, contact) << " |\n";
    t << "| peak contact force, median: reflex / stop / no reaction | " << num(median(pk_r), "%.1f")
      << " / " << num(median(pk_s), "%.1f") << " / " << num(median(pk_n), "%.1f") << " N |\n";
    t << "| peak force ratio no reaction / reaction, median: reflex / stop | "
      << num(median(ratio_r), "%.2f") << " / " << num(median(ratio_s), "%.2f") << " |\n";
    t << "| time above 20 N, median: reflex / stop / no reaction | " << num(median(t20_r), "%.0f")
      << " / " << num(median(t20_s), "%.0f") << " / " << num(median(t20_n), "%.0f") << " ms |\n";
    push_agg = {{"pushes", contact},
                {"detected", det},
                {"peak_force_median_reflex", median(pk_r)},
                {"peak_force_median_stop", median(pk_s)},
                {"peak_force_median_no_reaction", median(pk_n)},
                {"peak_ratio_median_reflex", median(ratio_r)},
                {"peak_ratio_median_stop", median(ratio_s)},
                {"over20_ms_median_reflex", median(t20_r)},
                {"over20_ms_median_stop", median(t20_s)},
                {"over20_ms_median_no_reaction", median(t20_n)}};
  }

  json agg = {{"impacts", pairs.size()},      {"with_contact", n_contact},
              {"detected", n_det},            {"delay_ms_median", median(delay)},
              {"delay_ms_max", maximum(delay)}, {"reaching_20N", n20},
              {"reaching_20N_detected", n20_det}, {"reaching_20N_within_5ms", n20_5ms},
              {"reaching_20N_missed_largest_joint_torque", missed20_torque},
              {"isolated_right_at_detection", n_iso},
              {"isolated_right_or_rule_at_detection", n_iso_rule},
              {"isolated_by_fit", n_peak},   {"isolated_right_by_fit", n_peak_ok},
              {"isolated_right_or_ambiguous_by_fit", n_peak_amb},
              {"fit_latency_ms_median", median(fit_latency)},
              {"force_error_median", median(ferr)}, {"force_error_median_links_4_7", median(ferr4)},
              {"peak_force_median_reflex", median(peak_r)},
              {"peak_force_median_no_reaction", median(peak_n)},
              {"contact_ms_median_reflex", median(dur_r)},
              {"contact_ms_median_no_reaction", median(dur_n)},
              {"runs_with_alarm_before_contact", n_pre},
              {"runs_with_false_alarm", n_pre_false}};

  // False alarms: the cases with their pushes, model mismatch, fast free motion.
  json fa = json::array();
  long fa_alarms = 0, fa_collision = 0;
  if (opt.false_alarms) {
    struct Variant {
      std::string name;
      double mass = 1.0;
      bool friction = false;
      bool fast = false;
    };
    const std::vector<Variant> variants = {{"pushes", 1.0, false, false},
                                           {"pushes, masses -10 %", 0.9, false, false},
                                           {"pushes, masses +10 %", 1.1, false, false},
                                           {"pushes, friction", 1.0, true, false},
                                           {"fast motion", 1.0, false, true},
                                           {"fast motion, masses +10 %", 1.1, false, true},
                                           {"fast motion, masses -10 %, friction", 0.9, true, true}};
    t << "\n| false-alarm run | case | s | collision-class cycles | ... false (no true crossing) | "
         "cycles the true accidental torque crosses the levels | contact-class cycles | "
         "links on the platform: peak torque | largest joint speed |\n"
         "|---|---|---|---|---|---|---|---|---|\n";
    for (const Variant& v : variants) {
      for (std::size_t c = 0; c < 3; ++c) {
        Scenario sc = base[c];
        sc.collision.enabled = true;
        sc.collision.reaction = "continue";
        sc.plant.mismatch.mass_scale = v.mass;
        if (v.friction) {
          sc.plant.mismatch.viscous = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05).finished();
          sc.plant.mismatch.coulomb = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05).finished();
        }
        if (v.fast) {
          std::mt19937_64 rng(opt.seed + 77 * c);
          add_motion(sc, desc, rng, 0.08, 0.4);
          sc.pushes.clear();
          sc.intervals.clear();
          sc.duration = 2.0;
        } else {
          sc.duration = std::min(sc.duration, opt.case_duration);
          std::vector<Push> keep;
          for (const Push& p : sc.pushes)
            if (p.t_end <= sc.duration) keep.push_back(p);
          sc.pushes = keep;
          std::vector<Interval> iv;
          for (const Interval& x : sc.intervals)
            if (x.end <= sc.duration) iv.push_back(x);
          sc.intervals = iv;
        }
        const RunFigures f = run_one(sc, nullptr);
        fa_alarms += f.false_alarm_cycles;
        fa_collision += f.collision_cycles;
        t << "| " << v.name << " | " << cases[c] << " | " << sc.duration << " | "
          << f.collision_cycles << " | " << f.false_alarm_cycles << " | "
          << f.truth_collision_cycles << " | " << f.contact_cycles << " | "
          << num(f.link_contact_peak, "%.1f") << " N m | "
          << num(f.max_speed, "%.2f") << " rad/s |\n";
        fa.push_back({{"variant", v.name},
                      {"case", cases[c]},
                      {"duration", sc.duration},
                      {"collision_cycles", f.collision_cycles},
                      {"contact_cycles", f.contact_cycles},
                      {"truth_collision_cycles", f.truth_collision_cycles},
                      {"false_alarm_cycles", f.false_alarm_cycles},
                      {"link_contact_peak", f.link_contact_peak},
                      {"max_speed", f.max_speed}});
      }
    }
    t << "\ncollision-class cycles over all false-alarm runs: " << fa_collision
      << ", false (no true crossing of the levels within 50 ms): " << fa_alarms << "\n";
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  t << "\nstudy: seed " << opt.seed << ", " << opt.count << " impacts, " << num(wall, "%.1f")
    << " s wall\n";
  agg["false_alarm_cycles"] = fa_alarms;
  agg["pushes"] = push_agg;
  agg["false_alarm_runs_collision_cycles"] = fa_collision;
  StudyResult res;
  res.table = t.str();
  res.json = {{"seed", opt.seed}, {"count", opt.count}, {"window", opt.window},
              {"aggregate", agg}, {"impacts", impacts}, {"false_alarm_runs", fa},
              {"wall_time_s", wall}};
  if (!opt.out_dir.empty()) {
    make_output_dir(opt.out_dir);
    std::ofstream j(opt.out_dir / "study.json");
    j << res.json.dump(1) << '\n';
    std::ofstream m(opt.out_dir / "table.md");
    m << res.table;
    if (!j || !m) throw OutputError("cannot write the study's outputs in " + opt.out_dir.string());
  }
  return res;
}

}  // namespace lwrctl::sim
