#include "lwrctl/sim/runner.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <unistd.h>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;
namespace fw = lwrctl::firmware;

json to_json(const Vec7& v) { return std::vector<double>(v.data(), v.data() + 7); }
json to_json(const Vec3& v) { return std::vector<double>(v.data(), v.data() + 3); }

// A named time window (one or more segments) over which errors are summarized.
struct Window {
  std::string name;
  std::vector<std::pair<double, double>> seg;
  bool contains(double t) const {
    for (const auto& [a, b] : seg)
      if (t >= a && t < b) return true;
    return false;
  }
};

// Scenario intervals, each followed by its recovery window "X+" (until the next
// interval starts or the run ends); "X.hold": the constant part of the pushes in X,
// 0.3 s after the ramp-up until the ramp-down (the paper's "constant interaction");
// and "all".
constexpr double kHoldSettle = 0.3;
std::vector<Window> make_windows(const Scenario& s, double duration) {
  std::vector<Interval> iv = s.intervals;
  std::sort(iv.begin(), iv.end(), [](const Interval& a, const Interval& b) { return a.start < b.start; });
  std::vector<Window> w;
  for (std::size_t i = 0; i < iv.size(); ++i) {
    w.push_back({iv[i].name, {{iv[i].start, std::min(iv[i].end, duration)}}});
    Window hold{iv[i].name + ".hold", {}};
    for (const Push& p : s.pushes)
      if (p.interval == iv[i].name && p.t_end - p.ramp > p.t_start + p.ramp + kHoldSettle)
        hold.seg.push_back({p.t_start + p.ramp + kHoldSettle, p.t_end - p.ramp});
    if (!hold.seg.empty()) w.push_back(hold);
    const double next = i + 1 < iv.size() ? iv[i + 1].start : duration;
    if (next > iv[i].end + 1e-9) w.push_back({iv[i].name + "+", {{iv[i].end, next}}});
  }
  // "pushes": every push interval (ramps included), i.e. all intervals except I.
  Window pushes{"pushes", {}};
  for (const Interval& x : iv)
    if (x.name != "I") pushes.seg.push_back({x.start, std::min(x.end, duration)});
  Window all_hold{"all.hold", {}};
  for (const Window& x : w)
    if (x.name.size() > 5 && x.name.compare(x.name.size() - 5, 5, ".hold") == 0)
      all_hold.seg.insert(all_hold.seg.end(), x.seg.begin(), x.seg.end());
  if (!all_hold.seg.empty()) w.push_back(all_hold);
  if (!pushes.seg.empty()) w.push_back(pushes);
  // "after": the recovery windows after the pushes (not after the initial interval I).
  Window after{"after", {}};
  for (const Window& x : w)
    if (x.name.size() > 1 && x.name.back() == '+' && x.name != "I+")
      after.seg.insert(after.seg.end(), x.seg.begin(), x.seg.end());
  if (!after.seg.empty()) w.push_back(after);
  w.push_back({"all", {{0.0, duration}}});
  return w;
}

struct Stat {
  double sum_sq = 0, max = 0;
  long n = 0;
  void add(double v) {
    sum_sq += v * v;
    max = std::max(max, std::abs(v));
    ++n;
  }
  double rms() const { return n ? std::sqrt(sum_sq / static_cast<double>(n)) : 0.0; }
};

struct FlagInfo {
  fw::Flag flag;
  const char* name;
};
constexpr FlagInfo kFlags[] = {
    {fw::Flag::kInputNonFinite, "input_non_finite"},   {fw::Flag::kInputOutOfRange, "input_out_of_range"},
    {fw::Flag::kTorqueSaturated, "torque_saturated"},  {fw::Flag::kJointLimit, "joint_limit"},
    {fw::Flag::kVelocityLimit, "velocity_limit"},      {fw::Flag::kSingular, "singular_dls"},
    {fw::Flag::kBasisSvd, "svd_basis"},                {fw::Flag::kExternalTorqueHigh, "external_torque_high"},
    {fw::Flag::kFallback, "fallback_joint_impedance"}, {fw::Flag::kForceIntegralClamped, "force_integral_clamped"},
};

const char* mode_name(fw::Mode m) {
  switch (m) {
    case fw::Mode::kNotStarted: return "not_started";
    case fw::Mode::kTasks: return "tasks";
    case fw::Mode::kToImpedance: return "to_impedance";
    case fw::Mode::kImpedance: return "impedance";
    case fw::Mode::kToTasks: return "to_tasks";
    case fw::Mode::kSafeHold: return "safe_hold";
  }
  return "?";
}

const char* status_name(fw::Status s) {
  switch (s) {
    case fw::Status::kOk: return "ok";
    case fw::Status::kNotConfigured: return "not configured";
    case fw::Status::kInvalidGain: return "invalid gain";
    case fw::Status::kInvalidTarget: return "invalid target";
    case fw::Status::kInvalidPartition: return "invalid Ott partition";
    case fw::Status::kInvalidInput: return "invalid input";
    case fw::Status::kNullSpaceUnstable: return "null-space damping too high for dt (see NullSpaceConfig)";
    case fw::Status::kSingularStart: return "singular task at q0";
  }
  return "?";
}

const char* axis_letters = "xyz";

template <class Stack>
json run_stack(const Scenario& sc, const RunOptions& ro) {
  const auto wall0 = std::chrono::steady_clock::now();
  const double duration = ro.duration.value_or(sc.duration);
  const double dt = sc.dt;
  // duration comes from the scenario (checked: >= dt) or from the caller (--duration,
  // RunOptions): refuse what would give no step or an overflowing step count.
  if (!(std::isfinite(duration) && duration >= dt && duration / dt < 1e12))
    throw std::invalid_argument(sc.file.string() + ": duration " + std::to_string(duration) +
                                " s: expected at least one step of dt = " + std::to_string(dt) + " s");
  const RobotDescription desc = load_description(sc.robot_file);

  // Plant, with the platform placed relative to the tool tip at q0.
  PlantOptions po = sc.plant;
  po.dt = dt;
  const auto T0 = dh_forward(desc, sc.q0);
  const Vec3 tip0 = T0[7].block<3, 3>(0, 0) * desc.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
  if (po.platform.enabled && sc.platform_gap_below_tip)
    po.platform.top_center = tip0 - Vec3(0, 0, *sc.platform_gap_below_tip);
  Plant plant(desc, po);
  plant.reset(sc.q0, sc.qd0);
  plant.set_pushes(sc.pushes);

  // Controller with the nominal model.
  const model::Params mp = model::nominal_params();
  model::Workspace ws{};
  model::update_kinematics(mp, ws, sc.q0);
  const Vec3 tip_m = ws.frame[model::index(model::Frame::kTool)].p;
  const Vec3 wrist_m = ws.frame[model::index(model::Frame::kWrist)].p;
  const Mat3 R_tool = ws.frame[model::index(model::Frame::kTool)].R;

  auto ctrl = std::make_unique<fw::Controller<Stack>>(mp);
  fw::Config<Stack> cfg = fw::default_config<Stack>();
  constexpr int kTasks = Stack::kNumTasks;
  constexpr std::size_t kTasksU = static_cast<std::size_t>(kTasks);
  std::array<Vec3, kTasksU> targets{};
  for (int i = 0; i < kTasks; ++i) {
    const TaskScenario& t = sc.tasks[static_cast<std::size_t>(i)];
    fw::TaskConfig& tc = cfg.tasks[static_cast<std::size_t>(i)];
    if (t.kind == "force") {
      tc.gains.kf_p = t.kf_p;
      tc.gains.kf_i = t.kf_i;
      tc.gains.kf_d = t.kf_d;
      tc.gains.force_integral_limit = t.integral_limit;
      tc.target.f_d = t.f_d;
    } else {
      tc.gains.kp = t.kp;
      tc.gains.kd = t.kd;
      if (t.kind == "orientation") {
        tc.target.R_d = R_tool;
      } else {
        const Vec3 p0 = t.point == "wrist" ? wrist_m : tip_m;
        tc.target.x_d = t.hold ? p0 : t.x_d;
        // Axes the task does not control keep the q0 value (only for the record).
        const std::uint8_t axes = Stack::kTables.tasks[static_cast<std::size_t>(i)].axes;
        for (int c = 0; c < 3; ++c)
          if ((axes & (1u << c)) == 0) tc.target.x_d[c] = p0[c];
      }
    }
    targets[static_cast<std::size_t>(i)] = tc.target.x_d;
  }
  const Vec7 q_d = sc.null_q_d.value_or(sc.q0);
  cfg.null_space.q_d = q_d;
  cfg.null_space.stiffness = sc.null_stiffness;
  cfg.null_space.damping = sc.null_damping;
  cfg.observer.gain = Vec7::Constant(sc.observer_gain);
  cfg.observer.discretization =
      sc.discretization == "euler" ? fw::ObserverDiscretization::kEuler : fw::ObserverDiscretization::kTrapezoid;
  cfg.observer.compensation = ro.observer;
  cfg.fallback.enabled = sc.fallback_enabled;
  cfg.fallback.tau_ext_limit = Vec7::Constant(sc.fallback_limit);
  cfg.nominal_dt = dt;
  if (const fw::Status st = ctrl->configure(cfg); st != fw::Status::kOk)
    throw std::runtime_error(sc.file.string() + ": the controller rejects the configuration: " + status_name(st));
  Measurement m = plant.measure();
  if (const fw::Status st = ctrl->start(m.q, m.qd, m.tip_force); st != fw::Status::kOk)
    throw std::runtime_error(sc.file.string() + ": the controller does not start at q0: " + status_name(st));

  const std::vector<Window> windows = make_windows(sc, duration);
  const std::size_t nw = windows.size();
  std::vector<std::vector<Stat>> task_stats(static_cast<std::size_t>(kTasks), std::vector<Stat>(nw));
  std::vector<Stat> obs_err(nw), obs_true(nw), q_dev(nw), contact_tau(nw);
  std::map<std::string, std::pair<long, double>> flag_events;
  json mode_changes = json::array();
  fw::Mode last_mode = fw::Mode::kNotStarted;
  const bool has_force = Stack::kHasForceTask;
  double contact_time = -1, settle_time = -1;
  double first_push = duration;
  for (const Push& p : sc.pushes) first_push = std::min(first_push, p.t_start);
  double force_err_last = 0;
  Vec7 tau_ext_true = Vec7::Zero();

  std::ofstream csv;
  if (!ro.out_dir.empty()) {
    std::filesystem::create_directories(ro.out_dir);
    csv.open(ro.out_dir / "timeseries.csv");
    if (!csv) throw std::runtime_error("cannot write " + (ro.out_dir / "timeseries.csv").string());
    csv << "t";
    for (const char* g : {"q", "qd", "tau", "r", "tau_ext_est", "tau_ext_true"})
      for (int j = 1; j <= 7; ++j) csv << ',' << g << j;
    for (int i = 0; i < kTasks; ++i) {
      const auto& spec = Stack::kTables.tasks[static_cast<std::size_t>(i)];
      if (spec.kind == fw::TaskKind::kForce) {
        csv << ",task" << i << "_f";
      } else {
        for (int c = 0; c < 3; ++c)
          if (spec.axes & (1u << c)) csv << ",task" << i << "_" << axis_letters[c];
      }
    }
    csv << ",quat_eta,quat_eps_x,quat_eps_y,quat_eps_z,f_tip_x,f_tip_y,f_tip_z,push_scale,fallback_blend,mode,"
           "status\n";
  }

  const long steps = std::lround(duration / dt);
  char buf[64];
  // Progress on a terminal only (a non-tty log would fill with carriage returns).
  const bool show_progress = ro.progress && duration > 1.0 && isatty(2);
  auto next_progress = wall0;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const fw::Input in{m.q, m.qd, m.tip_force, dt};
    const fw::Output<Stack>& out = ctrl->step(in);
    plant.step(out.tau);
    // Ground truth task errors from the plant (not the controller's view of itself).
    const Vec3 tip = plant.tool_tip();
    const Vec3 wrist = plant.frame(5).p;
    const Mat3 R = plant.frame(7).R;
    const Vec3 f_robot = -plant.contact_force_on_tool();  // robot on environment
    // Split the tool contact as eq. 1 does: f_f (the intentional part, along the axes
    // the controller's Config::contact_force names) and the accidental rest, e.g. the
    // tangential friction at the tip, which belongs to the true tau_ext.
    Vec3 f_intentional = Vec3::Zero();
    for (int c = 0; c < 3; ++c) {
      const bool on_force_axis = ((Stack::kForceAxes >> c) & 1u) != 0;
      if (cfg.contact_force == fw::ContactForce::kFullVector ||
          (cfg.contact_force == fw::ContactForce::kForceTaskAxes && on_force_axis))
        f_intentional[c] = f_robot[c];
    }
    const Eigen::Matrix<double, 3, 7> J_tip =
        plant.point_jacobian(7, desc.tool_tip_in_flange).topRows<3>();
    // A force F on the robot gives tau_ext = -J^T F; the robot's force on the
    // environment is -F.
    tau_ext_true = plant.tau_ext_pushes() + plant.tau_other_contacts() +
                   J_tip.transpose() * (f_robot - f_intentional);
    std::array<Vec3, kTasksU> err{};
    std::array<double, kTasksU> err_norm{};
    Eigen::Quaterniond quat(1, 0, 0, 0);
    for (int i = 0; i < kTasks; ++i) {
      const std::size_t si = static_cast<std::size_t>(i);
      const auto& spec = Stack::kTables.tasks[si];
      Vec3 e = Vec3::Zero();
      if (spec.kind == fw::TaskKind::kForce) {
        e[0] = cfg.tasks[si].target.f_d - f_robot[2];
        force_err_last = e[0];
      } else if (spec.kind == fw::TaskKind::kOrientation) {
        quat = Eigen::Quaterniond(Mat3(cfg.tasks[si].target.R_d * R.transpose()));
        if (quat.w() < 0) quat.coeffs() *= -1.0;  // shortest
        e = quat.vec();
      } else {
        const Vec3 p = spec.point == fw::TaskPoint::kWrist ? wrist : tip;
        const Vec3 d = targets[si] - p;
        for (int c = 0; c < 3; ++c)
          if (spec.axes & (1u << c)) e[c] = d[c];
      }
      err[si] = e;
      err_norm[si] = e.norm();
    }
    const double t_log = t;
    if (has_force) {
      if (contact_time < 0 && f_robot.norm() > 0.01) contact_time = t_log;
      if (t_log < first_push) {
        if (std::abs(force_err_last) > 0.1) settle_time = -1;
        else if (settle_time < 0 && contact_time >= 0) settle_time = t_log;
      }
    }
    const Vec7 q_true = plant.q();
    const double obs_e = (out.tau_ext_estimate - tau_ext_true).norm();
    // The intentional contact's joint torque J_f^T f (excluded from the observer, eq. 21).
    const double contact = (J_tip.transpose() * f_intentional).norm();
    for (std::size_t w = 0; w < nw; ++w) {
      if (!windows[w].contains(t_log)) continue;
      for (std::size_t i = 0; i < static_cast<std::size_t>(kTasks); ++i) task_stats[i][w].add(err_norm[i]);
      obs_err[w].add(obs_e);
      obs_true[w].add(tau_ext_true.norm());
      contact_tau[w].add(contact);
      q_dev[w].add((q_true - q_d).norm());
    }
    for (const FlagInfo& f : kFlags) {
      if (!out.status.has(f.flag)) continue;
      auto& ev = flag_events[f.name];
      if (ev.first++ == 0) ev.second = t_log;
    }
    if (out.mode != last_mode) {
      mode_changes.push_back({{"t", t_log}, {"mode", mode_name(out.mode)}});
      last_mode = out.mode;
    }

    if (csv.is_open() && k % sc.csv_every == 0) {
      std::string line;
      line.reserve(2048);
      auto put = [&](double v) {
        std::snprintf(buf, sizeof buf, ",%.7g", v);
        line += buf;
      };
      std::snprintf(buf, sizeof buf, "%.4f", t_log);
      line += buf;
      for (int j = 0; j < 7; ++j) put(m.q[j]);
      for (int j = 0; j < 7; ++j) put(m.qd[j]);
      for (int j = 0; j < 7; ++j) put(out.tau[j]);
      for (int j = 0; j < 7; ++j) put(out.residual[j]);
      for (int j = 0; j < 7; ++j) put(out.tau_ext_estimate[j]);
      for (int j = 0; j < 7; ++j) put(tau_ext_true[j]);
      for (int i = 0; i < kTasks; ++i) {
        const std::size_t si = static_cast<std::size_t>(i);
        const auto& spec = Stack::kTables.tasks[si];
        if (spec.kind == fw::TaskKind::kForce) {
          put(err[si][0]);
        } else {
          for (int c = 0; c < 3; ++c)
            if (spec.axes & (1u << c)) put(err[si][c]);
        }
      }
      put(quat.w());
      put(quat.x());
      put(quat.y());
      put(quat.z());
      const Measurement& mf = m;
      put(mf.tip_force[0]);
      put(mf.tip_force[1]);
      put(mf.tip_force[2]);
      double ps = 0;
      for (const Push& p : sc.pushes) ps = std::max(ps, p.scale(t_log));
      put(ps);
      put(out.fallback_blend);
      std::snprintf(buf, sizeof buf, ",%d,%u\n", static_cast<int>(out.mode), out.status.bits);
      line += buf;
      csv << line;
    }
    m = plant.measure();
    if (show_progress && (k & 255) == 0 && std::chrono::steady_clock::now() >= next_progress) {
      std::fprintf(stderr, "\r  %-8s %-12s t = %5.1f / %.1f s", sc.name.c_str(), ro.tag.c_str(), t, duration);
      std::fflush(stderr);
      next_progress += std::chrono::milliseconds(200);
    }
  }
  if (show_progress) std::fprintf(stderr, "\r%70s\r", "");

  // Summary.
  json s;
  s["scenario"] = sc.name;
  s["file"] = sc.file.string();
  s["description"] = sc.description;
  s["stack"] = stack_name(sc.stack);
  s["observer_compensation"] = ro.observer;
  s["duration"] = duration;
  s["dt"] = dt;
  s["plant"] = {{"mass_scale", po.mismatch.mass_scale},
                {"inertia_scale", po.mismatch.inertia_scale},
                {"viscous_friction", to_json(po.mismatch.viscous)},
                {"coulomb_friction", to_json(po.mismatch.coulomb)},
                {"platform", {{"enabled", po.platform.enabled},
                              {"top_center", to_json(po.platform.top_center)},
                              {"stiffness", po.platform.stiffness},
                              {"damping", po.platform.damping},
                              {"friction", po.platform.friction}}}};
  json jw = json::array();
  for (const Window& w : windows) {
    json seg = json::array();
    for (const auto& [a, b] : w.seg) seg.push_back({a, b});
    jw.push_back({{"name", w.name}, {"segments", seg}});
  }
  s["windows"] = jw;
  json ji = json::array();
  for (const Interval& i : sc.intervals) ji.push_back({{"name", i.name}, {"start", i.start}, {"end", i.end}});
  s["intervals"] = ji;
  json jp = json::array();
  for (const Push& p : sc.pushes)
    jp.push_back({{"interval", p.interval}, {"link", p.link}, {"point", to_json(p.point)},
                  {"force", to_json(p.force)}, {"start", p.t_start}, {"end", p.t_end}, {"ramp", p.ramp}});
  s["pushes"] = jp;
  json jt = json::array();
  for (int i = 0; i < kTasks; ++i) {
    const std::size_t si = static_cast<std::size_t>(i);
    const auto& spec = Stack::kTables.tasks[si];
    json t;
    t["index"] = i;
    t["level"] = spec.level + 1;
    t["kind"] = sc.tasks[si].kind;
    t["point"] = sc.tasks[si].point;
    t["label"] = sc.tasks[si].label;
    t["unit"] = spec.kind == fw::TaskKind::kForce ? "N" : spec.kind == fw::TaskKind::kOrientation ? "1" : "m";
    std::string ax;
    for (int c = 0; c < 3; ++c)
      if (spec.axes & (1u << c)) ax += axis_letters[c];
    t["axes"] = ax;
    if (spec.kind == fw::TaskKind::kPosition) t["target"] = to_json(targets[si]);
    json tw;
    for (std::size_t w = 0; w < nw; ++w) tw[windows[w].name] = {{"rms", task_stats[si][w].rms()}, {"max", task_stats[si][w].max}};
    t["windows"] = tw;
    jt.push_back(t);
  }
  s["tasks"] = jt;
  if (has_force) {
    s["force"] = {{"f_d", cfg.tasks[0].target.f_d},
                  {"contact_time", contact_time},
                  {"settle_time_0p1N", settle_time},
                  {"final_error", force_err_last}};
  }
  json ow;
  for (std::size_t w = 0; w < nw; ++w)
    ow[windows[w].name] = {{"rms_error", obs_err[w].rms()}, {"rms_true", obs_true[w].rms()},
                           {"max_true", obs_true[w].max}, {"rms_contact_torque", contact_tau[w].rms()}};
  s["observer"] = {{"gain", sc.observer_gain}, {"discretization", sc.discretization}, {"windows", ow}};
  json nd;
  for (std::size_t w = 0; w < nw; ++w) nd[windows[w].name] = {{"max_deviation", q_dev[w].max}, {"rms_deviation", q_dev[w].rms()}};
  const Vec7 qf = plant.q();
  s["null_space"] = {{"q_d", to_json(q_d)}, {"q_final", to_json(qf)}, {"q_final_minus_q_d", to_json(Vec7(qf - q_d))},
                     {"windows", nd}};
  json ev = json::object();
  for (const auto& [name, e] : flag_events) ev[name] = {{"cycles", e.first}, {"first_time", e.second}};
  s["safety"] = {{"events", ev}, {"mode_changes", mode_changes}};
  s["wall_time_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();

  if (!ro.out_dir.empty()) {
    csv.close();
    std::ofstream(ro.out_dir / "summary.json") << s.dump(2) << "\n";
    if (ro.plots) {
      const std::string cmd = "/usr/bin/python3 '" + (source_dir() / "sim_host" / "plot" / "plot_run.py").string() +
                              "' '" + ro.out_dir.string() + "'";
      if (std::system(cmd.c_str()) != 0) std::cerr << "warning: plotting failed: " << cmd << "\n";
    }
  }
  return s;
}

}  // namespace

json run_scenario(const Scenario& sc, const RunOptions& ro) {
  switch (sc.stack) {
    case StackKind::kCaseI: return run_stack<fw::CaseI>(sc, ro);
    case StackKind::kCaseII: return run_stack<fw::CaseII>(sc, ro);
    case StackKind::kCaseIII: return run_stack<fw::CaseIII>(sc, ro);
  }
  throw std::logic_error("unknown stack");
}

namespace {
std::string fmt(double v, const std::string& unit) {
  char b[48];
  if (unit == "m") std::snprintf(b, sizeof b, "%.3f mm", v * 1e3);
  else if (unit == "N") std::snprintf(b, sizeof b, "%.3f N", v);
  else std::snprintf(b, sizeof b, "%.2e", v);
  return b;
}
}  // namespace

std::string comparison_table(const std::vector<std::pair<json, json>>& runs) {
  std::ostringstream o;
  o << "| case | task | interval | RMS error with observer | without | ratio (without/with) |\n";
  o << "|---|---|---|---|---|---|\n";
  for (const auto& [with, without] : runs) {
    for (std::size_t i = 0; i < with["tasks"].size(); ++i) {
      const json& tw = with["tasks"][i];
      const json& tn = without["tasks"][i];
      const std::string unit = tw["unit"];
      for (const json& w : with["windows"]) {
        const std::string name = w["name"];
        // The table keeps the intervals, the union of the recovery windows and of the
        // constant-push windows, and the whole run; summary.json has every window.
        const bool keep = name == "after" || name == "all" || name == "all.hold" || name == "pushes" ||
                          (name.find('+') == std::string::npos && name.find('.') == std::string::npos);
        if (!keep) continue;
        const double a = tw["windows"][name]["rms"], b = tn["windows"][name]["rms"];
        char ratio[32];
        std::snprintf(ratio, sizeof ratio, "%.1f", a > 0 ? b / a : 0.0);
        o << "| " << with["scenario"].get<std::string>() << " | " << tw["label"].get<std::string>() << " | " << name
          << " | " << fmt(a, unit) << " | " << fmt(b, unit) << " | " << ratio << " |\n";
      }
    }
  }
  return o.str();
}

std::string run_demo(const std::filesystem::path& out_dir, const std::vector<std::string>& cases, bool plots,
                     std::optional<double> duration) {
  std::vector<std::pair<json, json>> runs;
  std::filesystem::create_directories(out_dir);
  for (const std::string& c : cases) {
    const Scenario sc = load_scenario(scenario_path(c));
    std::pair<json, json> pair;
    for (bool obs : {true, false}) {
      RunOptions ro;
      ro.observer = obs;
      ro.out_dir = out_dir / (sc.name + (obs ? "_obs" : "_noobs"));
      ro.plots = plots;
      ro.duration = duration;
      ro.tag = obs ? "observer" : "no observer";
      json s = run_scenario(sc, ro);
      std::cerr << "  " << sc.name << " (" << ro.tag << "): " << s["wall_time_s"].get<double>() << " s -> "
                << ro.out_dir.string() << "\n";
      (obs ? pair.first : pair.second) = std::move(s);
    }
    runs.push_back(std::move(pair));
  }
  const std::string table = comparison_table(runs);
  std::ofstream(out_dir / "table.md") << table;
  return table;
}

namespace {
constexpr const char* kUsage = R"(lwrctl-sim: the paper's case studies on a Bullet plant

usage:
  lwrctl-sim run NAME|FILE [--no-observer] [--out DIR] [--duration S] [--no-plots]
  lwrctl-sim run --scenario FILE [...]
  lwrctl-sim demo [--out DIR] [--duration S] [--no-plots] [--cases case1,case2,case3]
  lwrctl-sim --help

run    one scenario (NAME = case1, case2, case3 from sim_host/scenarios/, or a JSON
       file). Writes DIR/timeseries.csv, DIR/summary.json and DIR/*.png
       (default DIR: out/NAME_obs or out/NAME_noobs). --no-observer switches the
       observer compensation off (the observer still estimates, for the plots).
demo   all cases with and without the observer; prints the comparison table
       (case, task, interval, error with observer, error without, ratio) and
       writes DIR/table.md (default DIR: out/demo).
)";
}  // namespace

int cli_main(int argc, char** argv) {
  std::vector<std::string> a(argv + 1, argv + argc);
  if (a.empty() || a[0] == "--help" || a[0] == "-h" || a[0] == "help") {
    std::cout << kUsage;
    return a.empty() ? 2 : 0;
  }
  try {
    const std::string cmd = a[0];
    std::optional<std::string> scenario, out;
    std::optional<double> duration;
    bool observer = true, plots = true;
    std::vector<std::string> cases = {"case1", "case2", "case3"};
    for (std::size_t i = 1; i < a.size(); ++i) {
      auto value = [&](const char* opt) {
        if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
        return a[++i];
      };
      if (a[i] == "--help" || a[i] == "-h") {
        std::cout << kUsage;
        return 0;
      } else if (a[i] == "--no-observer") {
        observer = false;
      } else if (a[i] == "--no-plots") {
        plots = false;
      } else if (a[i] == "--out") {
        out = value("--out");
      } else if (a[i] == "--scenario") {
        scenario = value("--scenario");
      } else if (a[i] == "--duration") {
        const std::string v = value("--duration");
        char* end = nullptr;
        const double d = std::strtod(v.c_str(), &end);
        if (end == v.c_str() || *end != '\0' || !(d > 0) || !std::isfinite(d))
          throw std::invalid_argument("--duration: expected a finite number of seconds > 0");
        duration = d;
      } else if (a[i] == "--cases") {
        cases.clear();
        std::stringstream ss(value("--cases"));
        for (std::string c; std::getline(ss, c, ',');)
          if (!c.empty()) cases.push_back(c);
      } else if (cmd == "run" && !scenario && a[i].rfind("--", 0) != 0) {
        scenario = a[i];
      } else {
        throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
      }
    }
    if (cmd == "run") {
      if (!scenario) throw std::invalid_argument("run: which scenario? (see --help)");
      const Scenario sc = load_scenario(scenario_path(*scenario));
      RunOptions ro;
      ro.observer = observer;
      ro.plots = plots;
      ro.duration = duration;
      ro.tag = observer ? "observer" : "no observer";
      ro.out_dir = out ? std::filesystem::path(*out)
                       : std::filesystem::path("out") / (sc.name + (observer ? "_obs" : "_noobs"));
      const json s = run_scenario(sc, ro);
      std::cout << sc.name << " (" << ro.tag << ") done in " << s["wall_time_s"].get<double>() << " s: "
                << (ro.out_dir / "summary.json").string() << "\n";
      for (const json& t : s["tasks"]) {
        const std::string unit = t["unit"];
        std::cout << "  " << t["label"].get<std::string>() << ": RMS " << fmt(t["windows"]["all"]["rms"], unit)
                  << ", max " << fmt(t["windows"]["all"]["max"], unit) << "\n";
      }
      return 0;
    }
    if (cmd == "demo") {
      const auto t0 = std::chrono::steady_clock::now();
      const std::string table = run_demo(out ? std::filesystem::path(*out) : std::filesystem::path("out/demo"), cases,
                                         plots, duration);
      std::cout << table;
      std::cout << "demo: " << cases.size() * 2 << " runs in "
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() << " s\n";
      return 0;
    }
    throw std::invalid_argument("unknown command '" + cmd + "' (see --help)");
  } catch (const ScenarioError& e) {
    std::cerr << "lwrctl-sim: scenario error: " << e.what() << "\n";
    return 3;
  } catch (const std::invalid_argument& e) {
    std::cerr << "lwrctl-sim: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "lwrctl-sim: error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace lwrctl::sim
