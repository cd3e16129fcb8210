#include "lwrctl/sim/runner.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include "lwrctl/board/arm_bus.hpp"
#include "plant/ground_truth.hpp"
#include "record/replay.hpp"
#include "report/output.hpp"
#include "report/statistics.hpp"
#include "runs/closed_loop.hpp"
#include "runs/setup.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// What the run does with every cycle: ground truth from the plant, the finiteness
// check (a non-finite value stops the run), statistics, CSV row, progress line.
class Recorder final : public StepSink {
 public:
  Recorder(const Scenario& sc, const RunOptions& ro, double duration, GroundTruth& truth,
           RunStatistics& stats, CsvWriter* csv, const RobotDescription& desc,
           ReplayRecorder* replay = nullptr)
      : replay_(replay),
        desc_(desc),
        sc_(sc),
        ro_(ro),
        duration_(duration),
        truth_(truth),
        stats_(stats),
        csv_(csv),
        // Progress on a terminal only (a non-tty log would fill with carriage returns).
        show_progress_(ro.progress && duration > 1.0 && isatty(2)),
        next_progress_(Clock::now()) {}
  ~Recorder() override {
    if (show_progress_) std::fprintf(stderr, "\r%70s\r", "");
  }

  bool on_step(long k, double t, const Measurement& m, const ControllerReply& out,
               const Plant& plant) override {
    const TruthSample& tr = truth_.update(plant);
    if (const char* what = non_finite(m, out, tr)) {
      stopped_ = NonFinite{k, t, what};
      return false;
    }
    if (const char* what = stats_.add(t, tr, out)) {
      stopped_ = NonFinite{k, t, what};
      return false;
    }
    if (std::string what = plant_limit(plant, tr); !what.empty()) {
      plant_limit_ = NonFinite{k, t, what};
      return false;
    }
    if (csv_ && k % sc_.csv_every == 0) {
      double ps = 0;
      for (const Push& p : sc_.pushes) ps = std::max(ps, p.scale(t));
      csv_->write(t, m, out, tr, ps);
    }
    if (replay_) {
      const auto r0 = Clock::now();
      replay_->on_step(k, t, m, out, tr, plant);
      replay_time_ += Clock::now() - r0;
    }
    if (show_progress_ && (k & 255) == 0 && Clock::now() >= next_progress_) {
      std::fprintf(stderr, "\r  %-8s %-12s t = %5.1f / %.1f s", sc_.name.c_str(), ro_.tag.c_str(),
                   t, duration_);
      std::fflush(stderr);
      next_progress_ += std::chrono::milliseconds(200);
    }
    if (!out.bus_fault.empty()) {
      bus_fault_ = NonFinite{k, t, out.bus_fault};
      return false;
    }
    return true;
  }
  [[nodiscard]] const std::optional<NonFinite>& stopped() const { return stopped_; }
  [[nodiscard]] const std::optional<NonFinite>& bus_fault() const { return bus_fault_; }
  [[nodiscard]] const std::optional<NonFinite>& plant_limit() const { return plant_limit_; }

  [[nodiscard]] double replay_seconds() const {
    return std::chrono::duration<double>(replay_time_).count();
  }

 private:
  ReplayRecorder* replay_;
  Clock::duration replay_time_{};
  // A plant that reached Bullet's velocity clamp or left the joint limits has left the
  // physics it models (a real arm would have hit its end stops or its drives' limits):
  // the run stops there and is never reported as a result (issue 18).
  std::string plant_limit(const Plant& plant, const TruthSample& tr) const {
    const double clamp = plant.max_joint_velocity();
    for (int j = 0; j < 7; ++j) {
      if (std::abs(tr.qd[j]) >= 0.99 * clamp)
        return "joint " + std::to_string(j + 1) + " at Bullet's velocity clamp (" +
               num_text(tr.qd[j]) + " rad/s)";
      if (tr.q[j] < desc_.q_min[j] || tr.q[j] > desc_.q_max[j])
        return "joint " + std::to_string(j + 1) + " beyond its limit (q = " + num_text(tr.q[j]) +
               " rad, limits " + num_text(desc_.q_min[j]) + " .. " + num_text(desc_.q_max[j]) + ")";
    }
    return {};
  }

  static const char* non_finite(const Measurement& m, const ControllerReply& out,
                                const TruthSample& tr) {
    if (!m.q.allFinite() || !m.qd.allFinite() || !m.tip_force.allFinite())
      return "measurement (q, qd or tip force)";
    if (!out.tau.allFinite() || !out.residual.allFinite() || !out.tau_ext_estimate.allFinite() ||
        !std::isfinite(out.fallback_blend))
      return "controller output (tau, residual or tau_ext estimate)";
    if (!tr.finite())
      return "plant state (task errors, joint positions, contact force or true tau_ext)";
    return nullptr;
  }

  const RobotDescription& desc_;
  const Scenario& sc_;
  const RunOptions& ro_;
  double duration_;
  GroundTruth& truth_;
  RunStatistics& stats_;
  CsvWriter* csv_;
  bool show_progress_;
  Clock::time_point next_progress_;
  std::optional<NonFinite> stopped_, bus_fault_, plant_limit_;
};

// --duration that ends the run before some pushes or intervals: said, not silent
// (summary.json: pushes[].in_run = false, windows without samples = null).
void note_cut(const Scenario& sc, double duration) {
  std::string pushes, intervals;
  std::vector<std::string> named;  // an interval with two pushes (case3's D) is named once
  for (const Push& p : sc.pushes)
    if (p.t_start >= duration && std::find(named.begin(), named.end(), p.interval) == named.end()) {
      named.push_back(p.interval);
      pushes += (pushes.empty() ? "" : ", ") + p.interval;
    }
  for (const Interval& i : sc.intervals)
    if (i.start >= duration) intervals += (intervals.empty() ? "" : ", ") + i.name;
  if (pushes.empty() && intervals.empty()) return;
  std::cerr << "lwrctl-sim: note: " << sc.name << ": the run ends at " << num_text(duration)
            << " s, before";
  if (!pushes.empty()) std::cerr << " the pushes of " << pushes << " (not applied)";
  if (!pushes.empty() && !intervals.empty()) std::cerr << " and";
  if (!intervals.empty()) std::cerr << " the intervals " << intervals << " (no data)";
  std::cerr << "\n";
}

// An impact's target point must lie on its link's collision surface (a point inside the
// link or off it would make the scripted path aim at nothing the plant can touch).
void check_impact_points(const Scenario& sc, const Plant& plant) {
  for (std::size_t i = 0; i < sc.plant.impactors.size(); ++i) {
    const Impactor& m = sc.plant.impactors[i];
    const Plant::LinkShape& sh = plant.link_shape(m.link);
    const Vec3 d = m.point - sh.center;
    double distance = 0;
    if (sh.half_length <= 0) {
      distance = std::abs(d.norm() - sh.radius);
    } else {
      const double axial = d.dot(sh.axis);
      const double radial = (d - axial * sh.axis).norm();
      const double beyond = std::max(0.0, std::abs(axial) - sh.half_length);
      distance = beyond > 0 ? std::hypot(beyond, std::max(0.0, radial - sh.radius))
                            : std::abs(radial - sh.radius);
    }
    if (distance > 2e-3)
      throw ScenarioError(sc.file.string() + ": field 'impacts[" + std::to_string(i) +
                          "].point': " + num_text(1e3 * distance) +
                          " mm from the surface of link " + std::to_string(m.link) +
                          " (expected a point on it, within 2 mm)");
  }
}

}  // namespace

OptionNames OptionNames::python() {
  OptionNames n;
  n.duration = "duration";
  n.max_steps = "max_steps";
  n.max_csv_bytes = "the CSV bound (RunLimits::max_csv_bytes)";
  n.transport = "transport";
  n.torque_object = "torque_object";
  n.bus_layout = "bus_layout";
  n.drive_fault_at = "drive_fault_at";
  n.feedback_loss_at = "feedback_loss_at";
  n.feedback_loss_cycles = "feedback_loss_cycles";
  n.canopen = "transport=\"canopen\"";
  n.cases = "cases";
  n.transports = "transports";
  return n;
}

namespace {

// A time option: finite and > 0 (the command line's parse_duration()).
void check_time(const std::string& name, double v) {
  if (!(std::isfinite(v) && v > 0))
    throw std::invalid_argument(name + ": expected a number > 0 s, got " + num_text(v));
}

// A transport of a run or of the demo: direct or canopen.
void check_transport(const std::string& name, const std::string& transport) {
  if (transport != "direct" && transport != "canopen")
    throw std::invalid_argument(name + ": expected direct or canopen, got '" +
                                transport.substr(0, 40) + "'");
}

// A value of the bus's options, by the board library's parser of it (parse_torque_object(),
// parse_bus_layout(): one list of the accepted values), its message naming the option.
template <class Parse>
void check_bus_value(const std::string& name, const std::optional<std::string>& value,
                     Parse parse) {
  if (!value) return;
  try {
    (void)parse(*value);
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();  // "torque object: expected ..., got '...'"
    throw std::invalid_argument(name + what.substr(what.find(':')));
  }
}

}  // namespace

void apply_run_request(const RunRequest& r, double scenario_duration, const OptionNames& names,
                       RunOptions& ro) {
  check_transport(names.transport, r.transport);
  const bool canopen = r.transport == "canopen";
  // Options of the bus would silently do nothing in a direct run.
  const auto need_canopen = [&](bool given, const std::string& name) {
    if (given && !canopen) throw std::invalid_argument(name + " needs " + names.canopen);
  };
  need_canopen(r.drive_fault_at.has_value(), names.drive_fault_at);
  need_canopen(r.torque_object.has_value(), names.torque_object);
  need_canopen(r.bus_layout.has_value(), names.bus_layout);
  need_canopen(r.feedback_loss_at.has_value(), names.feedback_loss_at);
  need_canopen(r.feedback_loss_cycles.has_value(), names.feedback_loss_cycles);
  check_bus_value(names.torque_object, r.torque_object, board::parse_torque_object);
  check_bus_value(names.bus_layout, r.bus_layout, board::parse_bus_layout);
  if (r.duration) check_time(names.duration, *r.duration);
  const double end = r.duration.value_or(scenario_duration);
  // A fault at or after the end never happens: the run would report none.
  const auto inside = [&](const std::optional<double>& t, const std::string& name) {
    if (!t) return;
    check_time(name, *t);
    if (*t >= end)
      throw std::invalid_argument(name + ": " + num_text(*t) +
                                  " s is not before the end of the run (" + num_text(end) + " s)");
  };
  inside(r.drive_fault_at, names.drive_fault_at);
  inside(r.feedback_loss_at, names.feedback_loss_at);
  if (r.feedback_loss_at.has_value() != r.feedback_loss_cycles.has_value())
    throw std::invalid_argument(
        r.feedback_loss_at ? names.feedback_loss_at + " needs " + names.feedback_loss_cycles
                           : names.feedback_loss_cycles + " needs " + names.feedback_loss_at);
  constexpr long long kMaxLossCycles = 1'000'000'000;
  if (r.feedback_loss_cycles &&
      (*r.feedback_loss_cycles < 1 || *r.feedback_loss_cycles > kMaxLossCycles))
    throw std::invalid_argument(
        names.feedback_loss_cycles + ": expected a whole number from 1 to " +
        std::to_string(kMaxLossCycles) + ", got " + std::to_string(*r.feedback_loss_cycles));
  ro.transport = r.transport;
  if (r.torque_object) ro.torque_object = *r.torque_object;
  if (r.bus_layout) ro.bus_layout = *r.bus_layout;
  ro.duration = r.duration;
  ro.drive_fault_at = r.drive_fault_at;
  ro.feedback_loss_at = r.feedback_loss_at;
  ro.feedback_loss_cycles = static_cast<int>(r.feedback_loss_cycles.value_or(0));
  ro.names = names;
}

json run_scenario(const Scenario& sc, const RunOptions& ro) {
  const auto wall0 = Clock::now();
  const RunPlan plan = plan_run(sc, ro);
  const RobotDescription desc = load_robot(sc);
  if (ro.duration) note_cut(sc, plan.duration);

  const PlantOptions po = plant_options(sc, desc, plan.dt);
  Plant plant(desc, po);
  check_impact_points(sc, plant);
  plant.reset(sc.q0, sc.qd0);
  plant.set_pushes(sc.pushes);

  ControllerSetup ctl = make_controller(sc, ro, plan.dt);
  std::optional<CsvWriter> csv;
  if (!ro.out_dir.empty()) check_csv_bound(sc, ro, plan, ctl.layout);
  const Measurement first = plant.measure();

  GroundTruth truth(desc, ctl.layout);
  double first_push = plan.duration;
  for (const Push& p : sc.pushes) first_push = std::min(first_push, p.t_start);
  RunStatistics stats(make_windows(sc, plan.duration), truth.layout(), first_push, ctl.q_d);
  stats.set_velocity_limits(desc.qd_max);
  if (!ro.out_dir.empty()) {
    make_output_dir(ro.out_dir);
    csv.emplace(ro.out_dir / "timeseries.csv", truth.layout(), ro.limits.max_csv_bytes);
  }

  std::optional<ReplayRecorder> replay;  // issue 22; built before the controller starts
  if (!ro.out_dir.empty() && (ro.replay || ro.mcap))
    replay.emplace(sc, truth.layout(), plant, po, plan.duration, plan.dt);

  // Last before the loop: a controller on the bus (lwrctl-sim plant) runs from here on.
  start_controller(sc, *ctl.transport, first, plan.dt);
  long steps_run = 0;
  std::optional<NonFinite> stopped, bus_fault, plant_stop;
  double replay_s = 0;
  {
    Recorder rec(sc, ro, plan.duration, truth, stats, csv ? &*csv : nullptr, desc,
                 replay ? &*replay : nullptr);
    steps_run = run_closed_loop(plant, *ctl.transport, first, plan.dt, plan.steps, rec);
    stopped = rec.stopped();
    bus_fault = rec.bus_fault();
    plant_stop = rec.plant_limit();
    replay_s = rec.replay_seconds();
  }
  ctl.transport->finish();
  if (csv) csv->close();
  if (!ro.out_dir.empty()) ctl.transport->write_outputs(ro.out_dir);

  SummaryInput in{
      sc, ro, plan.duration, plan.dt, plan.steps, steps_run, po, truth.layout(), stats, ctl.q_d,
      // After a non-finite stop the plant holds NaN: the last sample's q.
      stopped ? stats.last_q().value_or(sc.q0) : plant.q(), stopped, csv ? &*csv : nullptr,
      std::chrono::duration<double>(Clock::now() - wall0).count()};
  in.bus_fault = bus_fault;
  in.plant_limit = plant_stop;
  json s = make_summary(in);
  if (replay)
    s["replay"] = write_replay_outputs(*replay, ro, sc.name + " (" + ro.tag + ")", replay_s);
  if (!ro.out_dir.empty()) {
    write_text_file(ro.out_dir / "summary.json", s.dump(2) + "\n");
    if (ro.plots) {
      if (csv->rows() >= 2)
        run_plots(ro.out_dir);
      else
        std::cerr << "lwrctl-sim: " << sc.name << ": no plots: fewer than two CSV rows\n";
    }
  }
  return s;
}

int run_exit_code(const json& summary, bool check) {
  const json& r = summary.at("result");
  const std::string status = r.at("status").get<std::string>();
  if (status == "bus_fault") return kExitBus;
  if (status == "plant_limit") return kExitPlantLimit;
  if (status == "non_finite" || !r.at("complete").get<bool>()) return kExitNonFinite;
  if (check && status != "ok") return kExitCheck;
  return kExitOk;
}

namespace {

// "" for a run that ended "ok", else e.g. " [fallback]".
std::string mark(const json& run) {
  const std::string st = run["result"]["status"].get<std::string>();
  if (st == "ok") return "";
  if (st == "non_finite") return " [non-finite]";
  if (st == "safe_hold") return " [safe hold]";
  if (st == "bus_fault") return " [bus fault]";
  if (st == "plant_limit") return " [plant limit]";
  return " [" + st + "]";
}

std::string describe(const json& run) {
  const json& r = run["result"];
  const std::string st = r["status"].get<std::string>();
  char b[160];
  for (const char* k : {"bus_fault", "plant_limit"}) {
    if (st != k) continue;
    std::snprintf(b, sizeof b, "stopped at t = %.4f s: %s", r[k]["t"].get<double>(),
                  r[k]["what"].get<std::string>().c_str());
    return b;
  }
  if (st == "non_finite") {
    std::snprintf(b, sizeof b, "stopped at t = %.4f s, non-finite %s",
                  r["non_finite"]["t"].get<double>(),
                  r["non_finite"]["what"].get<std::string>().c_str());
    return b;
  }
  std::string s;
  for (const char* k : {"safe_hold", "fallback"}) {
    if (r[k].is_null()) continue;
    std::snprintf(b, sizeof b, "%s%s from t = %.4f s (%ld cycles)", s.empty() ? "" : "; ",
                  std::string(k) == "safe_hold" ? "safe hold" : "fallback (section 5.4)",
                  r[k]["first_time"].get<double>(), r[k]["cycles"].get<long>());
    s += b;
  }
  return s;
}

}  // namespace

std::string comparison_table(const std::vector<std::pair<json, json>>& runs) {
  std::ostringstream o;
  o << "| case | task | interval | RMS error with observer | without | ratio (without/with) |\n";
  o << "|---|---|---|---|---|---|\n";
  std::vector<std::string> notes;
  for (const auto& [with, without] : runs) {
    const std::string mw = mark(with), mn = mark(without);
    for (std::size_t i = 0; i < with["tasks"].size(); ++i) {
      const json& tw = with["tasks"][i];
      const json& tn = without["tasks"][i];
      const std::string unit = tw["unit"];
      for (const json& w : with["windows"]) {
        const std::string name = w["name"];
        // The table keeps the intervals, the union of the recovery windows and of the
        // constant-push windows, and the whole run; summary.json has every window.
        const bool keep =
            name == "after" || name == "all" || name == "all.hold" || name == "pushes" ||
            (name.find('+') == std::string::npos && name.find('.') == std::string::npos);
        if (!keep) continue;
        const json& a = tw["windows"][name]["rms"];
        const json& b = tn["windows"][name]["rms"];
        char ratio[32] = "n/a";
        if (a.is_number() && b.is_number() && a.get<double>() > 0)
          std::snprintf(ratio, sizeof ratio, "%.1f", b.get<double>() / a.get<double>());
        o << "| " << with["scenario"].get<std::string>() << " | " << tw["label"].get<std::string>()
          << " | " << name << " | " << format_task_value(a, unit) << mw << " | "
          << format_task_value(b, unit) << mn << " | " << ratio << " |\n";
      }
    }
    for (const json* r : {&with, &without})
      if (!mark(*r).empty())
        notes.push_back(
            (*r)["scenario"].get<std::string>() +
            ((*r)["observer_compensation"].get<bool>() ? " with observer" : " without observer") +
            ": " + describe(*r));
  }
  if (!notes.empty()) {
    o << "\nRuns that did not end \"ok\" (marked above; summary.json \"result\"):\n";
    for (const std::string& n : notes) o << "- " << n << "\n";
  }
  return o.str();
}

std::string transport_table(const std::vector<std::pair<json, json>>& runs) {
  std::ostringstream o;
  o << "| case | observer | task | interval | RMS error direct | canopen |\n";
  o << "|---|---|---|---|---|---|\n";
  for (const auto& [dr, cr] : runs) {
    const std::string md = mark(dr), mc = mark(cr);
    const bool obs =
        dr["observer_compensation"].is_boolean() ? dr["observer_compensation"].get<bool>() : true;
    for (std::size_t i = 0; i < dr["tasks"].size(); ++i) {
      const json& td = dr["tasks"][i];
      const json& tc = cr["tasks"][i];
      const std::string unit = td["unit"];
      for (const char* name : {"pushes", "all.hold", "all"}) {
        o << "| " << dr["scenario"].get<std::string>() << " | " << (obs ? "with" : "without")
          << " | " << td["label"].get<std::string>() << " | " << name << " | "
          << format_task_value(td["windows"][name]["rms"], unit) << md << " | "
          << format_task_value(tc["windows"][name]["rms"], unit) << mc << " |\n";
      }
    }
  }
  return o.str();
}

DemoResult run_demo(const DemoOptions& d) {
  std::vector<std::pair<json, json>> runs;
  std::vector<std::pair<json, json>> by_transport;
  make_output_dir(d.out_dir);
  DemoResult res;
  if (d.transports.empty() || d.transports.size() > 2)
    throw std::invalid_argument(d.names.transports + ": one or two transports");
  for (const std::string& tr : d.transports) check_transport(d.names.transports, tr);
  if (d.transports.size() == 2 && d.transports[0] == d.transports[1])
    throw std::invalid_argument(d.names.transports + ": '" + d.transports[0] + "' twice");
  if (d.duration) check_time(d.names.duration, *d.duration);
  // Every case's runs go to folders by its scenario name: two cases of one name would
  // overwrite each other's (checked before the first run).
  std::vector<Scenario> scenarios;
  for (const std::string& c : d.cases) {
    scenarios.push_back(load_scenario(scenario_path(c)));
    for (std::size_t i = 0; i + 1 < scenarios.size(); ++i)
      if (scenarios[i].name == scenarios.back().name)
        throw std::invalid_argument(d.names.cases + ": '" + d.cases[i] + "' and '" + c +
                                    "' are both scenario '" + scenarios.back().name +
                                    "' (their run folders would overwrite each other)");
  }
  for (const Scenario& sc : scenarios) {
    std::pair<json, json> pair;
    for (bool obs : {true, false}) {
      json first_transport;
      for (std::size_t ti = 0; ti < d.transports.size(); ++ti) {
        const std::string& tr = d.transports[ti];
        RunOptions ro;
        ro.observer = obs;
        ro.transport = tr;
        ro.torque_object = d.torque_object;
        ro.out_dir =
            d.out_dir / (sc.name + (obs ? "_obs" : "_noobs") + (tr == "direct" ? "" : "_" + tr));
        ro.plots = d.plots;
        ro.duration = d.duration;
        ro.limits = d.limits;
        ro.mcap = d.mcap;
        ro.replay = d.replay;
        ro.names = d.names;
        ro.tag = std::string(obs ? "observer" : "no observer") + (tr == "direct" ? "" : ", " + tr);
        json s = run_scenario(sc, ro);
        std::cerr << "  " << sc.name << " (" << ro.tag << "): " << s["wall_time_s"].get<double>()
                  << " s -> " << ro.out_dir.string() << "\n";
        res.runs.push_back(s);
        if (ti == 0) {
          first_transport = s;
          (obs ? pair.first : pair.second) = std::move(s);
        } else {
          by_transport.emplace_back(first_transport, std::move(s));
        }
      }
    }
    runs.push_back(std::move(pair));
  }
  res.table = comparison_table(runs);
  if (d.transports.size() == 2)
    res.table += "\nThe same runs through both transports (" + d.transports[0] + " vs " +
                 d.transports[1] + "; docs/results.md, \"Through the CANopen bus\"):\n\n" +
                 transport_table(by_transport);
  write_text_file(d.out_dir / "table.md", res.table);
  return res;
}

std::string run_demo(const std::filesystem::path& out_dir, const std::vector<std::string>& cases,
                     bool plots, std::optional<double> duration) {
  DemoOptions d;
  d.out_dir = out_dir;
  d.cases = cases;
  d.plots = plots;
  d.duration = duration;
  return run_demo(d).table;
}

}  // namespace lwrctl::sim
