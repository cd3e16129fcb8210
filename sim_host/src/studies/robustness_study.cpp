// The randomized robustness study (robustness_study.hpp; docs/results.md, "Robustness").
#include "lwrctl/sim/robustness_study.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "lwrctl/sim/plant.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "report/output.hpp"
#include "runs/parallel.hpp"
#include "runs/setup.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;

constexpr const char* kCaseNames[3] = {"case1", "case2", "case3"};
// The design region's friction per joint, graded from the shoulder to the wrist (viscous
// [N m s/rad] and Coulomb [N m] alike; docs/controller.md, "Stability margin").
constexpr double kFrictionMax[7] = {0.5, 0.5, 0.3, 0.3, 0.1, 0.05, 0.02};
constexpr double kPushStart[2] = {2.0, 4.0};  // s; each push lasts kPushLength
constexpr double kPushLength = 1.6;

// SplitMix64: independent streams per (seed, run).
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

json read_json(const std::filesystem::path& f) {
  std::ifstream in(f);
  if (!in) throw std::runtime_error("cannot read " + f.string());
  return json::parse(in);
}

json vec_json(const Vec3& v) { return json::array({v[0], v[1], v[2]}); }
json vec_json(const Vec7& v) {
  json a = json::array();
  for (int i = 0; i < 7; ++i) a.push_back(v[i]);
  return a;
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v(n(rng), n(rng), n(rng));
  while (v.norm() < 1e-9) v = Vec3(n(rng), n(rng), n(rng));
  return v.normalized();
}

// One case as the study starts it: its scenario document, the plant at q0 (link shapes and
// Jacobians for the pushes' points and torques) and the joint velocity limits.
struct CaseBase {
  std::filesystem::path file;
  json doc;
  Scenario sc;
  std::unique_ptr<Plant> plant;
  Vec7 qd_max = Vec7::Ones();
  double fallback_limit = 40;
};

// A point on link's collision surface (DH frame of the link), uniformly over the side of
// the cylinder (the tool sphere for link 7).
Vec3 surface_point(const Plant::LinkShape& s, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  if (s.half_length <= 0.0) return s.center + s.radius * random_unit(rng);
  const Vec3 any = std::abs(s.axis.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 e1 = s.axis.cross(any).normalized();
  const Vec3 e2 = s.axis.cross(e1);
  const double phi = std::numbers::pi * u(rng);
  return s.center + s.half_length * u(rng) * s.axis +
         s.radius * (std::cos(phi) * e1 + std::sin(phi) * e2);
}

struct Sample {
  int index = 0;
  int case_index = 0;
  bool observer = true;
  json doc;                 // the run's scenario
  json nominal_doc;         // its nominal twin: nominal plant, exact sensors, the same pushes
  json plant_doc;           // its plant twin: the run's own plant, exact sensors, same pushes
  double push_torque = 0;   // largest joint torque of a push at q0 [N m]
  bool push_inside = true;  // push torque within the design region (kDesignPushShare)
  json conditions;          // the drawn conditions, for the table and robustness.json
};

// Draws run i's conditions (docs/results.md lists the ranges).
Sample draw(const RobustnessOptions& o, int i, const CaseBase& base) {
  std::mt19937_64 rng(mix(mix(o.seed) ^ static_cast<std::uint64_t>(i)));
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  auto uniform = [&](double a, double b) { return a + (b - a) * u01(rng); };
  auto log_uniform = [&](double a, double b) { return a * std::pow(b / a, u01(rng)); };
  auto pick = [&](int n) { return static_cast<int>(std::min<double>(n - 1, u01(rng) * n)); };
  Sample s;
  s.index = i;
  s.case_index = i % 3;
  s.observer = (i / 3) % 2 == 0;
  json d = base.doc;
  d["name"] = "robust_s" + std::to_string(o.seed) + "_" + std::to_string(i);
  d["description"] =
      std::string("robustness study run ") + std::to_string(i) + " (seed " +
      std::to_string(o.seed) + ") on " + kCaseNames[s.case_index] +
      (s.observer ? ", with the observer" : ", without the observer (--no-observer)");
  d["duration"] = o.duration;
  d.erase("csv_every");
  // The plant: link masses and inertias, friction.
  Vec7 link_scale, viscous, coulomb;
  for (int k = 0; k < 7; ++k) {
    link_scale[k] = uniform(0.6, 1.5);
    viscous[k] = uniform(0.0, kFrictionMax[k]);
    coulomb[k] = uniform(0.0, kFrictionMax[k]);
  }
  json plant = d.value("plant", json::object());
  plant["link_mass_scale"] = vec_json(link_scale);
  plant["viscous_friction"] = vec_json(viscous);
  plant["coulomb_friction"] = vec_json(coulomb);
  // The sensors.
  json sensor;
  sensor["encoder_counts_per_rev"] = std::round(std::pow(2.0, uniform(16.0, 22.0)));
  sensor["q_noise"] = uniform(0.0, 2e-4);
  sensor["qd_noise"] = uniform(0.0, 2e-2);
  sensor["delay_cycles"] = pick(3);
  sensor["force_noise"] = uniform(0.0, 0.5);
  sensor["force_bias"] = vec_json(Vec3(uniform(0.0, 1.0) * random_unit(rng)));
  sensor["seed"] = static_cast<double>(rng() >> 12);
  json glitches = json::array();
  const int n_glitches = pick(4);
  for (int g = 0; g < n_glitches; ++g) {
    const int joint = 1 + pick(7);
    const bool velocity = u01(rng) < 0.5;
    const double sign = u01(rng) < 0.5 ? -1.0 : 1.0;
    const double size = velocity ? sign * log_uniform(0.01, 3.0) * base.qd_max[joint - 1]
                                 : sign * log_uniform(1e-4, 0.2);
    glitches.push_back({{"time", uniform(0.5, o.duration - 0.2)},
                        {"joint", joint},
                        {"channel", velocity ? "qd" : "q"},
                        {"size", size}});
  }
  sensor["glitches"] = glitches;
  plant["sensor"] = sensor;
  d["plant"] = plant;
  // Case I's tool starts 5 mm above the platform: the force sensor is tared there.
  d["sensing"] = {{"estimator", o.estimator},
                  {"estimator_process_scale", o.estimator_process_scale}};
  if (s.case_index == 0) d["sensing"]["tare_force_at_start"] = true;
  // The pushes, and the intervals they are reported in.
  json pushes = json::array();
  json intervals = json::array({{{"name", "I"}, {"start", 0.0}, {"end", kPushStart[0]}}});
  const char* names[2] = {"A", "B"};
  for (int p = 0; p < 2; ++p) {
    const int link = 1 + pick(7);
    const Vec3 point = surface_point(base.plant->link_shape(link), rng);
    const Vec3 force = uniform(5.0, 40.0) * random_unit(rng);
    const double ramp = uniform(0.1, 0.3);
    const Vec7 tau = base.plant->point_jacobian(link, point).topRows<3>().transpose() * force;
    s.push_torque = std::max(s.push_torque, tau.cwiseAbs().maxCoeff());
    pushes.push_back({{"interval", names[p]},
                      {"link", link},
                      {"point", vec_json(point)},
                      {"force", vec_json(force)},
                      {"start", kPushStart[p]},
                      {"end", kPushStart[p] + kPushLength},
                      {"ramp", ramp}});
    intervals.push_back({{"name", names[p]},
                         {"start", kPushStart[p]},
                         {"end", std::min(o.duration, kPushStart[p] + kPushLength + 0.2)}});
  }
  d["pushes"] = pushes;
  d["intervals"] = intervals;
  s.push_inside = s.push_torque <= kDesignPushShare * base.fallback_limit;
  s.doc = d;
  // The nominal twin.
  json n = d;
  n["name"] = d["name"].get<std::string>() + "_nominal";
  json np = base.doc.value("plant", json::object());
  n["plant"] = np;
  n["sensing"] = {{"encoder_counts_per_rev", 0},
                  {"q_noise", 0},
                  {"qd_noise", 0},
                  {"estimator", o.estimator},  // exact sensors: the estimator takes them as they are
                  {"estimator_process_scale", o.estimator_process_scale}};
  s.nominal_doc = n;
  // The plant twin: the run's plant (masses, friction) with the nominal twin's exact sensors,
  // so that run / plant twin is what the sensors cost and plant twin / nominal twin what
  // the plant's model error costs.
  json pt = d;
  pt["name"] = d["name"].get<std::string>() + "_plant";
  pt["plant"].erase("sensor");
  pt["sensing"] = n["sensing"];
  s.plant_doc = pt;
  s.conditions = {{"case", kCaseNames[s.case_index]},
                  {"observer", s.observer},
                  {"link_mass_scale", vec_json(link_scale)},
                  {"sensor", sensor},
                  {"pushes", pushes},
                  {"push_torque", s.push_torque}};
  return s;
}

struct Outcome {
  std::string status, nominal_status;
  std::set<std::string> events, nominal_events;
  double ratio = 0;          // worst task: RMS over the pushes' constant parts / nominal's
  std::string ratio_task;    // which task
  double sensing_ratio = 0;  // the same against the plant twin (what the sensors cost)
  double plant_ratio = 0;    // plant twin against nominal twin (what the model error costs)
  double peak_velocity = 0;  // max_j |qd_j| / qd_max_j (truth)
  std::string error;         // a run that could not be made (scenario error)
};

// Events that mean the loop did not hold (issue 18's done-when).
constexpr const char* kBadEvents[] = {"fallback_joint_impedance", "velocity_limit",
                                      "velocity_inconsistent",    "input_out_of_range",
                                      "input_non_finite",         "fault_latched"};

double hold_rms(const json& task) {
  const json& w = task["windows"]["all.hold"];
  return w["rms"].is_null() ? 0.0 : w["rms"].get<double>();
}

Outcome run_sample(const Sample& s, const std::filesystem::path& file) {
  Outcome out;
  RunOptions ro;
  ro.observer = s.observer;
  ro.plots = false;
  ro.progress = false;
  try {
    const json run = run_scenario(scenario_from_json(s.doc, file), ro);
    const json nom = run_scenario(scenario_from_json(s.nominal_doc, file), ro);
    const json pt = run_scenario(scenario_from_json(s.plant_doc, file), ro);
    out.status = run["result"]["status"].get<std::string>();
    out.nominal_status = nom["result"]["status"].get<std::string>();
    for (const auto& [name, e] : run["safety"]["events"].items()) out.events.insert(name);
    for (const auto& [name, e] : nom["safety"]["events"].items()) out.nominal_events.insert(name);
    const json& pk = run["safety"]["peak_velocity"];
    if (pk.is_object()) out.peak_velocity = pk["ratio_to_limit"].get<double>();
    for (std::size_t t = 0; t < run["tasks"].size(); ++t) {
      const double a = hold_rms(run["tasks"][t]);
      const double b = hold_rms(nom["tasks"][t]);
      const double c = hold_rms(pt["tasks"][t]);
      // A task the nominal run holds to within 1 um / 1e-6 rad / 1e-3 N: compared with that floor.
      const std::string unit = run["tasks"][t]["unit"].get<std::string>();
      const double floor = unit == "N" ? 1e-3 : 1e-6;
      const double r = a / std::max(b, floor);
      if (r > out.ratio) {
        out.ratio = r;
        out.ratio_task = run["tasks"][t]["label"].get<std::string>();
      }
      out.sensing_ratio = std::max(out.sensing_ratio, a / std::max(c, floor));
      out.plant_ratio = std::max(out.plant_ratio, c / std::max(b, floor));
    }
  } catch (const std::exception& e) {
    out.status = "error";
    out.error = e.what();
  }
  return out;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

bool held(const std::string& status, const std::set<std::string>& events) {
  if (status != "ok") return false;
  for (const char* e : kBadEvents)
    if (events.contains(e)) return false;
  return true;
}
bool held(const Outcome& o) { return held(o.status, o.events); }
// Inside the design region: the pushes within their share of the fallback limit, and the
// nominal twin (nominal plant, exact sensors) itself held: a push that throws the nominal
// arm against a joint limit or past a velocity limit (e.g. on the wrist without the
// observer) is beyond the controller, not a matter of robustness.
bool inside(const Sample& s, const Outcome& o) {
  return s.push_inside && held(o.nominal_status, o.nominal_events);
}

std::string fmt(double v, const char* f = "%.3g") {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

}  // namespace

RobustnessResult run_robustness_study(const RobustnessOptions& o) {
  if (o.count < 1 || o.count > 100000) throw std::invalid_argument("--count: expected 1 to 100000");
  if (o.jobs < 1 || o.jobs > 64) throw std::invalid_argument("--jobs: expected 1 to 64");
  if (!(o.duration >= kPushStart[1] + kPushLength + 0.2 && o.duration <= 60))
    throw std::invalid_argument("--duration: expected " +
                                num_text(kPushStart[1] + kPushLength + 0.2) +
                                " to 60 s (both pushes and their recovery)");
  if (o.worst < 0 || o.worst > 1000) throw std::invalid_argument("--worst: expected 0 to 1000");
  const auto t0 = std::chrono::steady_clock::now();
  std::array<CaseBase, 3> bases;
  for (int c = 0; c < 3; ++c) {
    CaseBase& b = bases[static_cast<std::size_t>(c)];
    b.file = scenario_path(kCaseNames[c]);
    b.doc = read_json(b.file);
    b.sc = load_scenario(b.file);
    const RobotDescription desc = load_robot(b.sc);
    b.qd_max = desc.qd_max;
    b.fallback_limit = b.sc.fallback_limit;
    b.plant = std::make_unique<Plant>(desc, plant_options(b.sc, desc, b.sc.dt));
    b.plant->reset(b.sc.q0, b.sc.qd0);
  }
  std::vector<Sample> samples;
  samples.reserve(static_cast<std::size_t>(o.count));
  for (int i = 0; i < o.count; ++i)
    samples.push_back(draw(o, i, bases[static_cast<std::size_t>(i % 3)]));

  std::vector<Outcome> outcomes(samples.size());
  parallel_runs(
      o.count, o.jobs,
      [&](int i) {
        const auto k = static_cast<std::size_t>(i);
        outcomes[k] =
            run_sample(samples[k], bases[static_cast<std::size_t>(samples[k].case_index)].file);
      },
      "robustness", o.progress);

  // Aggregates per case and observer setting, over the runs inside the design region.
  struct Group {
    int runs = 0, inside = 0, held = 0, not_ok = 0;
    std::map<std::string, int> status, events;
    std::vector<double> ratios, sensing_ratios, plant_ratios;
  };
  std::map<std::string, Group> groups;
  Group all, outside;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const Sample& s = samples[k];
    const Outcome& r = outcomes[k];
    const std::string key =
        std::string(kCaseNames[s.case_index]) + (s.observer ? " obs" : " no-obs");
    const bool in = inside(s, r);
    for (Group* g : {&groups[key], &all}) {
      ++g->runs;
      if (!in) continue;
      ++g->inside;
      if (held(r)) ++g->held;
      ++g->status[r.status];
      for (const std::string& e : r.events) ++g->events[e];
      g->ratios.push_back(r.ratio);
      g->sensing_ratios.push_back(r.sensing_ratio);
      g->plant_ratios.push_back(r.plant_ratio);
    }
    if (!in) {
      ++outside.runs;
      if (held(r)) ++outside.held;
      ++outside.status[r.status];
    }
  }
  std::ostringstream t;
  t << "Robustness study: " << o.count << " runs, seed " << o.seed << " (Cases I-III with and "
    << "without the observer, " << num_text(o.duration)
    << " s each, pushes A at 2 s and B at 4 s)\n\n";
  t << "Inside the design region (push torque <= " << num_text(kDesignPushShare * 100)
    << " % of the fallback limit at q0, and the nominal twin held): " << all.inside << " of "
    << all.runs << " runs. "
    << "\"held\": ended ok with no fallback, safe hold, velocity-limit, inconsistent-sensor or "
       "input-guard event. Error ratio: the worst task's RMS error over the pushes' constant "
       "parts against the run's nominal twin (nominal plant, exact sensors, same pushes). "
       "Second, not the issue's metric: the sensing ratio, the same against the run's plant twin "
       "(its own plant: masses, friction; exact sensors), what the sensors cost; and the plant "
       "ratio, the plant twin against the nominal twin, what the model error costs.\n\n";
  t << "| runs | inside | held | error ratio median | p95 | max | sensing ratio median | p95 | "
       "plant ratio median | p95 |\n|---|---|---|---|---|---|---|---|---|---|\n";
  auto row = [&](const std::string& name, const Group& g) {
    t << "| " << name << " | " << g.inside << " | " << g.held << " ("
      << fmt(100.0 * g.held / std::max(1, g.inside), "%.1f") << " %) | "
      << fmt(quantile(g.ratios, 0.5)) << " | " << fmt(quantile(g.ratios, 0.95)) << " | "
      << fmt(g.ratios.empty() ? std::nan("") : *std::max_element(g.ratios.begin(), g.ratios.end()))
      << " | " << fmt(quantile(g.sensing_ratios, 0.5)) << " | "
      << fmt(quantile(g.sensing_ratios, 0.95)) << " | " << fmt(quantile(g.plant_ratios, 0.5))
      << " | " << fmt(quantile(g.plant_ratios, 0.95)) << " |\n";
  };
  for (const auto& [name, g] : groups) row(name + " (" + std::to_string(g.runs) + ")", g);
  row("all (" + std::to_string(all.runs) + ")", all);
  t << "\nEnd status (inside):";
  for (const auto& [st, n] : all.status) t << " " << st << " " << n << ";";
  t << "\nEvents (inside; runs with at least one cycle of):";
  for (const auto& [e, n] : all.events) t << " " << e << " " << n << ";";
  t << "\nOutside the design region: " << outside.runs << " runs, held " << outside.held
    << " (end status ";
  for (const auto& [st, n] : outside.status) t << st << " " << n << "; ";
  t << ")\n";

  // The worst runs: not held first, then by error ratio.
  std::vector<std::size_t> order(samples.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const bool ha = held(outcomes[a]) || !inside(samples[a], outcomes[a]),
               hb = held(outcomes[b]) || !inside(samples[b], outcomes[b]);
    if (ha != hb) return !ha;
    return outcomes[a].ratio > outcomes[b].ratio;
  });
  if (!o.out_dir.empty()) make_output_dir(o.out_dir);
  const int worst = std::min<int>(o.worst, o.count);
  if (worst > 0) {
    t << "\nWorst runs (inside the design region and not held first, then by error ratio):\n\n"
      << "| run | case | observer | status | events | error ratio (task) | push torque | reproduce "
         "|\n"
      << "|---|---|---|---|---|---|---|---|\n";
  }
  json worst_json = json::array();
  for (int w = 0; w < worst; ++w) {
    const std::size_t k = order[static_cast<std::size_t>(w)];
    const Sample& s = samples[k];
    const Outcome& r = outcomes[k];
    std::string events;
    for (const std::string& e : r.events) events += (events.empty() ? "" : ", ") + e;
    std::string reproduce = "-";
    if (!o.out_dir.empty()) {
      const std::filesystem::path f = o.out_dir / (s.doc["name"].get<std::string>() + ".json");
      write_text_file(f, s.doc.dump(1) + "\n");
      reproduce = "`lwrctl-sim run " + f.string() + (s.observer ? "" : " --no-observer") + "`";
    }
    t << "| " << s.index << " | " << kCaseNames[s.case_index] << " | "
      << (s.observer ? "on" : "off") << " | " << r.status << (inside(s, r) ? "" : " (outside)")
      << " | " << (events.empty() ? "-" : events) << " | " << fmt(r.ratio) << " (" << r.ratio_task
      << ") | " << fmt(s.push_torque, "%.1f") << " N m | " << reproduce << " |\n";
    worst_json.push_back(s.index);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  t << "\n"
    << 3 * o.count << " simulations (each run, its nominal twin and its plant twin) in " << fmt(wall, "%.0f")
    << " s with " << o.jobs << " job(s)\n";

  RobustnessResult res;
  res.table = t.str();
  json runs = json::array();
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const Outcome& r = outcomes[k];
    json e = samples[k].conditions;
    e["index"] = samples[k].index;
    e["status"] = r.status;
    e["nominal_status"] = r.nominal_status;
    e["events"] = std::vector<std::string>(r.events.begin(), r.events.end());
    e["held"] = held(r);
    e["inside_design_region"] = inside(samples[k], r);
    e["nominal_events"] =
        std::vector<std::string>(r.nominal_events.begin(), r.nominal_events.end());
    e["error_ratio"] = r.ratio;
    e["error_ratio_task"] = r.ratio_task;
    e["sensing_ratio"] = r.sensing_ratio;
    e["plant_ratio"] = r.plant_ratio;
    e["peak_velocity_ratio"] = r.peak_velocity;
    if (!r.error.empty()) e["error"] = r.error;
    runs.push_back(e);
  }
  auto group_json = [](const Group& g) {
    return json{{"runs", g.runs},
                {"inside", g.inside},
                {"held", g.held},
                {"status", g.status},
                {"events", g.events},
                {"error_ratio_median", quantile(g.ratios, 0.5)},
                {"error_ratio_p95", quantile(g.ratios, 0.95)},
                {"error_ratio_max",
                 g.ratios.empty() ? 0.0 : *std::max_element(g.ratios.begin(), g.ratios.end())},
                {"sensing_ratio_median", quantile(g.sensing_ratios, 0.5)},
                {"sensing_ratio_p95", quantile(g.sensing_ratios, 0.95)},
                {"plant_ratio_median", quantile(g.plant_ratios, 0.5)},
                {"plant_ratio_p95", quantile(g.plant_ratios, 0.95)}};
  };
  json gj;
  for (const auto& [name, g] : groups) gj[name] = group_json(g);
  res.json = {{"seed", o.seed},
              {"count", o.count},
              {"duration", o.duration},
              {"jobs", o.jobs},
              {"all", group_json(all)},
              {"groups", gj},
              {"outside", group_json(outside)},
              {"worst", worst_json},
              {"runs", runs},
              {"wall_time_s", wall}};
  if (!o.out_dir.empty()) {
    write_text_file(o.out_dir / "robustness.json", res.json.dump(1) + "\n");
    write_text_file(o.out_dir / "table.md", res.table);
  }
  return res;
}

}  // namespace lwrctl::sim
