#include "record/replay.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "lwrctl/sim/runner.hpp"
#include "report/output.hpp"

#ifndef LWRCTL_REPLAY_BUNDLE
#define LWRCTL_REPLAY_BUNDLE ""
#endif

namespace lwrctl::sim {

namespace fw = lwrctl::firmware;

namespace {

// Compact number text: 5 significant digits (0.01 mm at 1 m), no trailing zeros.
void put_number(std::string& s, double v) {
  if (!std::isfinite(v)) {
    s += "null";
    return;
  }
  char b[32];
  const auto r = std::to_chars(b, b + sizeof b, v, std::chars_format::general, 5);
  s.append(b, r.ptr);
}

// Times: fixed to the microsecond, trailing zeros dropped (5 significant digits would be
// 10 ms resolution past 100 s, 5 cycles off where events are "at their cycle").
void put_time(std::string& s, double t) {
  if (!std::isfinite(t)) {
    s += "null";
    return;
  }
  char b[48];
  const auto r = std::to_chars(b, b + sizeof b, t, std::chars_format::fixed, 6);
  std::string_view v(b, static_cast<std::size_t>(r.ptr - b));
  while (v.size() > 1 && v.back() == '0') v.remove_suffix(1);
  if (v.back() == '.') v.remove_suffix(1);
  s += v;
}

void put_array(std::string& s, const std::vector<double>& v) {
  s += '[';
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    put_number(s, v[i]);
  }
  s += ']';
}

void put_array(std::string& s, const std::vector<int>& v) {
  s += '[';
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(v[i]);
  }
  s += ']';
}

nlohmann::json vec(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

const char* task_kind(fw::TaskKind k) {
  switch (k) {
    case fw::TaskKind::kPosition:
      return "position";
    case fw::TaskKind::kForce:
      return "force";
    case fw::TaskKind::kOrientation:
      return "orientation";
  }
  return "?";
}

std::string read_file(const std::filesystem::path& f) {
  std::ifstream in(f, std::ios::binary);
  if (!in) return {};
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// "</script" inside an inline script would end it.
std::string script_safe(const std::string& in) {
  std::string s;
  s.reserve(in.size() + 64);
  for (std::size_t i = 0; i < in.size(); ++i) {
    s += in[i];
    if (in[i] == '<' && i + 1 < in.size() && in[i + 1] == '/') s += '\\';
  }
  return s;
}

std::string html_text(const std::string& in) {
  std::string s;
  for (char c : in) {
    if (c == '<')
      s += "&lt;";
    else if (c == '>')
      s += "&gt;";
    else if (c == '&')
      s += "&amp;";
    else
      s += c;
  }
  return s;
}

}  // namespace

ReplayRecorder::Series& ReplayRecorder::add_series(const std::string& name, int stride) {
  series_.push_back({name, stride, {}});
  return series_.back();
}

const ReplayRecorder::Series& ReplayRecorder::get(const std::string& name) const {
  for (const Series& s : series_)
    if (s.name == name) return s;
  throw std::logic_error("replay: no series " + name);
}

ReplayRecorder::ReplayRecorder(const Scenario& sc, const TaskLayout& layout, const Plant& plant,
                               const PlantOptions& po, double duration, double dt)
    : sc_(sc), layout_(layout) {
  const long steps = std::max(1L, std::lround(duration / dt));
  // 50 Hz, finer for short runs (an impact lasts milliseconds): at least kMinReplaySamples.
  every_ =
      std::max(1L, std::lround(std::min(kReplaySamplePeriod, duration / kMinReplaySamples) / dt));
  if (steps / every_ + 1 > kMaxReplaySamples) every_ = steps / (kMaxReplaySamples - 1) + 1;

  int task_cols = 0;
  for (std::size_t i = 0; i < layout.size(); ++i) {
    task_labels_.push_back(i < sc.tasks.size() ? sc.tasks[i].label : "task " + std::to_string(i));
    ++task_cols;
  }
  const int np = static_cast<int>(sc.pushes.size());
  const int ni = static_cast<int>(plant.impacts().size());
  series_.reserve(20);
  auto idx = [&](const std::string& n, int stride) {
    add_series(n, stride);
    return series_.size() - 1;
  };
  frames_ = idx("frames", 8 * 7);  // DH frames 0..7: position, quaternion (x, y, z, w)
  tip_ = idx("tool_tip", 3);
  q_ = idx("q", 7);
  tau_est_ = idx("tau_ext_est", 7);
  tau_true_ = idx("tau_ext_true", 7);
  residual_ = idx("residual", 7);
  f_tip_ = idx("f_tip", 3);          // measured (F/T sensor), robot on environment
  f_contact_ = idx("f_contact", 3);  // platform on the tool (plant's contact impulses)
  task_err_ = idx("task_error", task_cols);
  push_point_ = idx("push_point", 3 * np);
  push_force_ = idx("push_force", 3 * np);
  coll_force_ = idx("collision_force", 3);
  coll_point_ = idx("collision_point", 3);
  imp_pos_ = idx("impactor_position", 3 * ni);
  imp_force_ = idx("impactor_force", 3 * ni);
  imp_point_ = idx("impactor_point", 3 * ni);
  imp_contact_ = idx("impactor_contact", ni);
  blend_ = idx("fallback_blend", 1);

  // The static scene: the plant's collision shapes in their DH frames (Plant::link_shape,
  // the Bullet cylinders and the tool sphere), the platform, targets, pushes, impactors.
  nlohmann::json s;
  nlohmann::json links = nlohmann::json::array();
  for (int l = 1; l <= kJoints; ++l) {
    const Plant::LinkShape& sh = plant.link_shape(l);
    links.push_back({{"center", vec(sh.center)},
                     {"axis", vec(sh.axis)},
                     {"half_length", sh.half_length},
                     {"radius", sh.radius}});
  }
  s["links"] = links;
  const PlatformOptions& pf = po.platform;
  s["platform"] = {{"enabled", pf.enabled},
                   {"top_center", vec(pf.top_center)},
                   {"half_extents", vec(pf.half_extents)}};
  nlohmann::json tasks = nlohmann::json::array();
  for (std::size_t i = 0; i < layout.size(); ++i) {
    const fw::TaskSpec& sp = layout.specs[i];
    const fw::TaskTarget& tg = layout.targets[i];
    tasks.push_back({{"label", task_labels_[i]},
                     {"kind", task_kind(sp.kind)},
                     {"point", sp.point == fw::TaskPoint::kToolTip ? "tool_tip" : "wrist"},
                     {"axes", sp.axes},
                     {"x_d", vec(tg.x_d)},
                     {"f_d", tg.f_d},
                     {"unit", sp.kind == fw::TaskKind::kPosition ? "m"
                              : sp.kind == fw::TaskKind::kForce  ? "N"
                                                                 : ""}});
  }
  s["tasks"] = tasks;
  nlohmann::json pushes = nlohmann::json::array();
  for (const Push& p : sc.pushes)
    pushes.push_back({{"interval", p.interval},
                      {"link", p.link},
                      {"force", vec(p.force)},
                      {"start", p.t_start},
                      {"end", p.t_end}});
  s["pushes"] = pushes;
  nlohmann::json imps = nlohmann::json::array();
  for (const Impactor& im : po.impactors)
    imps.push_back(
        {{"link", im.link}, {"radius", im.radius}, {"mass", im.mass}, {"time", im.time}});
  s["impactors"] = imps;
  s["dt"] = dt;
  s["sample_every"] = every_;
  s["duration"] = duration;
  s["modes"] = {"not started", "tasks",       "to impedance", "impedance (5.4)",   "to tasks",
                "safe hold",   "hold torque", "fault",        "collision reaction"};
  scene_ = s.dump();

  const std::size_t n = static_cast<std::size_t>(steps / every_ + 2);
  t_.reserve(n);
  for (Series& se : series_) se.v.reserve(n * static_cast<std::size_t>(se.stride));
}

void ReplayRecorder::on_step(long k, double t, const Measurement& m, const ControllerReply& out,
                             const TruthSample& truth, const Plant& plant) {
  const fw::CollisionReport& c = out.collision;
  const ReplayEvent ev{t, static_cast<std::uint8_t>(out.mode),
                       static_cast<std::uint8_t>(c.contact_class), c.link, c.reacting};
  if (!have_event_ || ev.mode != last_event_.mode ||
      ev.contact_class != last_event_.contact_class || ev.link != last_event_.link ||
      ev.reacting != last_event_.reacting) {
    if (events_.size() < kMaxReplayEvents)
      events_.push_back(ev);
    else
      ++events_dropped_;
    last_event_ = ev;
    have_event_ = true;
  }
  if (k % every_ != 0) return;
  t_.push_back(t);
  auto put3 = [](Series& s, const Vec3& v) { s.v.insert(s.v.end(), {v.x(), v.y(), v.z()}); };
  auto put7 = [](Series& s, const Vec7& v) { s.v.insert(s.v.end(), v.data(), v.data() + 7); };
  Series& fr = series_[frames_];
  for (int i = 0; i <= kJoints; ++i) {
    const Pose p = plant.frame(i);
    const Eigen::Quaterniond qt(p.R);
    fr.v.insert(fr.v.end(), {p.p.x(), p.p.y(), p.p.z(), qt.x(), qt.y(), qt.z(), qt.w()});
  }
  put3(series_[tip_], plant.tool_tip());
  put7(series_[q_], m.q);
  put7(series_[tau_est_], out.tau_ext_estimate);
  // The true accidental torque: the ground truth's (pushes, contacts on the links, the
  // tool's force off the force-task axes) and the impactors' (Plant::tau_ext_impacts).
  put7(series_[tau_true_], Vec7(truth.tau_ext + plant.tau_ext_impacts()));
  put7(series_[residual_], out.residual);
  put3(series_[f_tip_], m.tip_force);
  put3(series_[f_contact_], plant.contact_force_on_tool());
  for (std::size_t i = 0; i < layout_.size(); ++i)
    series_[task_err_].v.push_back(i < truth.task_error_norm.size() ? truth.task_error_norm[i]
                                                                    : 0.0);
  for (const Push& p : sc_.pushes) {
    const Pose f = plant.frame(p.link);
    put3(series_[push_point_], Vec3(f.R * p.point + f.p));
    put3(series_[push_force_], Vec3(p.scale(t) * p.force));
  }
  put3(series_[coll_force_], c.force);
  put3(series_[coll_point_], c.point);
  for (std::size_t i = 0; i < plant.impacts().size(); ++i) {
    const ImpactTruth& it = plant.impacts()[i];
    put3(series_[imp_pos_], plant.impactor_position(i));
    put3(series_[imp_force_], it.force);
    put3(series_[imp_point_], it.point);
    series_[imp_contact_].v.push_back(it.contact ? it.link : 0);
  }
  series_[blend_].v.push_back(out.fallback_blend);
  mode_.push_back(static_cast<int>(out.mode));
  contact_class_.push_back(static_cast<int>(c.contact_class));
  coll_link_.push_back(c.link);
  coll_fitted_.push_back(c.fitted ? 1 : 0);
}

std::string ReplayRecorder::data_json(const std::string& title) const {
  std::string s;
  s.reserve(64 * 1024 + t_.size() * 1200);
  nlohmann::json meta = {{"title", title}, {"scenario", sc_.name}};
  s += "{\"meta\":" + meta.dump() + ",\"scene\":" + scene_ + ",\"t\":[";
  for (std::size_t i = 0; i < t_.size(); ++i) {
    if (i) s += ',';
    put_time(s, t_[i]);
  }
  s += ']';
  for (const Series& se : series_) {
    s += ",\"" + se.name + "\":{\"stride\":" + std::to_string(se.stride) + ",\"v\":";
    put_array(s, se.v);
    s += '}';
  }
  s += ",\"mode\":";
  put_array(s, mode_);
  s += ",\"contact_class\":";
  put_array(s, contact_class_);
  s += ",\"collision_link\":";
  put_array(s, coll_link_);
  s += ",\"collision_fitted\":";
  put_array(s, coll_fitted_);
  s += ",\"events\":[";
  for (std::size_t i = 0; i < events_.size(); ++i) {
    const ReplayEvent& e = events_[i];
    if (i) s += ',';
    s += '[';
    put_time(s, e.t);
    char b[48];
    std::snprintf(b, sizeof b, ",%d,%d,%d,%d]", e.mode, e.contact_class, e.link,
                  e.reacting ? 1 : 0);
    s += b;
  }
  s += "],\"events_dropped\":" + std::to_string(events_dropped_) + "}";
  return s;
}

std::filesystem::path ReplayRecorder::write_html(const std::filesystem::path& dir,
                                                 const std::string& title,
                                                 const std::string& name) const {
  const std::filesystem::path tmpl_file = source_dir() / "sim_host/replay/replay.html.in";
  const std::string bundle = read_file(LWRCTL_REPLAY_BUNDLE);
  if (bundle.empty()) {
    std::cerr << "lwrctl-sim: no replay.html: the 3D viewer was not built (npm packages missing at "
                 "build time; run scripts/deps demo, then rebuild)\n";
    return {};
  }
  std::string html = read_file(tmpl_file);
  if (html.empty()) throw OutputError("replay: cannot read " + tmpl_file.string());
  auto fill = [&](const std::string& key, const std::string& text) {
    const std::size_t p = html.find(key);
    if (p == std::string::npos)
      throw OutputError("replay: " + key + " missing in " + tmpl_file.string());
    html.replace(p, key.size(), text);
  };
  // The data first: the viewer bundle is inserted after it, so nothing in the bundle is
  // searched for the placeholder.
  fill("@LWRCTL_TITLE@", html_text(title));
  fill("@LWRCTL_DATA@", script_safe(data_json(title)));
  fill("@LWRCTL_VIEWER@", script_safe(bundle));
  if (html.size() > kMaxReplayBytes)
    throw OutputError("replay: " + (dir / name).string() + " would be " +
                      std::to_string(html.size()) + " bytes, over the limit of " +
                      std::to_string(kMaxReplayBytes));
  const std::filesystem::path f = dir / name;
  write_text_file(f, html);
  return f;
}

nlohmann::json write_replay_outputs(const ReplayRecorder& rec, const RunOptions& ro,
                                    const std::string& title, double record_s) {
  using Clock = std::chrono::steady_clock;
  const auto w0 = Clock::now();
  nlohmann::json j = {{"samples", rec.samples()}};
  j["sample_every_cycles"] = rec.every();
  j["events"] = rec.events().size();
  if (ro.replay) {
    const std::filesystem::path f = rec.write_html(ro.out_dir, title);
    j["html"] = f.empty() ? nlohmann::json() : nlohmann::json(f.string());
    if (!f.empty()) j["html_bytes"] = std::filesystem::file_size(f);
  }
  if (ro.mcap) {
    const std::filesystem::path f = rec.write_mcap(ro.out_dir / "run.mcap");
    j["mcap"] = f.string();
    j["mcap_bytes"] = std::filesystem::file_size(f);
  }
  j["record_s"] = record_s;
  j["write_s"] = std::chrono::duration<double>(Clock::now() - w0).count();
  return j;
}

}  // namespace lwrctl::sim
