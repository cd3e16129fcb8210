#include "report/output.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <system_error>

namespace lwrctl::sim {

std::string format_task_value(const nlohmann::json& v, const std::string& unit) {
  if (!v.is_number()) return "no data";
  const double x = v.get<double>();
  char b[48];
  if (unit == "m")
    std::snprintf(b, sizeof b, "%.3f mm", x * 1e3);
  else if (unit == "N")
    std::snprintf(b, sizeof b, "%.3f N", x);
  else
    std::snprintf(b, sizeof b, "%.2e", x);
  return b;
}

namespace fw = lwrctl::firmware;
using nlohmann::json;

namespace {

constexpr const char* kAxisLetters = "xyz";
// The longest ",%.7g" of a finite double: ",-1.234567e-308".
constexpr std::uintmax_t kMaxValueBytes = 15;
constexpr std::size_t kVectorColumns = 6 * 7;         // q, qd, tau, r, tau_ext_est, tau_ext_true
constexpr std::size_t kTailValueColumns = 4 + 3 + 2;  // quaternion, f_tip, push_scale, blend

json to_json(const Vec7& v) { return std::vector<double>(v.data(), v.data() + 7); }
json to_json(const Vec3& v) { return std::vector<double>(v.data(), v.data() + 3); }

// Value or null (no samples).
json opt(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

std::size_t task_columns(const TaskLayout& layout) {
  std::size_t n = 0;
  for (const fw::TaskSpec& s : layout.specs)
    n += s.kind == fw::TaskKind::kForce ? 1 : static_cast<std::size_t>(s.dim);
  return n;
}

std::string axes_text(std::uint8_t axes) {
  std::string ax;
  for (int c = 0; c < 3; ++c)
    if (axes & (1u << c)) ax += kAxisLetters[c];
  return ax;
}

[[noreturn]] void fail_write(const std::filesystem::path& file, int err) {
  throw OutputError("cannot write " + file.string() +
                    (err ? std::string(": ") + std::strerror(err) : ""));
}

}  // namespace

std::string num_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

std::string CsvWriter::header(const TaskLayout& layout) {
  std::string h = "t";
  for (const char* g : {"q", "qd", "tau", "r", "tau_ext_est", "tau_ext_true"})
    for (int j = 1; j <= 7; ++j) h += std::string(",") + g + std::to_string(j);
  for (std::size_t i = 0; i < layout.size(); ++i) {
    const fw::TaskSpec& spec = layout.specs[i];
    if (spec.kind == fw::TaskKind::kForce) {
      h += ",task" + std::to_string(i) + "_f";
    } else {
      for (int c = 0; c < 3; ++c)
        if (spec.axes & (1u << c)) h += ",task" + std::to_string(i) + "_" + kAxisLetters[c];
    }
  }
  h += ",quat_eta,quat_eps_x,quat_eps_y,quat_eps_z,f_tip_x,f_tip_y,f_tip_z,push_scale,fallback_"
       "blend,mode,"
       "status\n";
  return h;
}

std::uintmax_t CsvWriter::max_row_bytes(const TaskLayout& layout, double t_max) {
  char b[400];
  const int t_len = std::snprintf(b, sizeof b, "%.4f", t_max);
  const std::uintmax_t values = kVectorColumns + task_columns(layout) + kTailValueColumns;
  // ",%d,%u\n": mode (a uint8) and the 32-bit status.
  return static_cast<std::uintmax_t>(t_len > 0 ? t_len : 0) + values * kMaxValueBytes + 4 + 11 + 1;
}

CsvWriter::CsvWriter(std::filesystem::path file, const TaskLayout& layout, std::uintmax_t max_bytes)
    : file_(std::move(file)), layout_(layout), max_bytes_(max_bytes) {
  errno = 0;
  out_.open(file_, std::ios::binary | std::ios::trunc);
  if (!out_) fail_write(file_, errno);
  line_.reserve(2048);
  put(header(layout_));
}

void CsvWriter::put(std::string_view s) {
  if (bytes_ + s.size() > max_bytes_)
    throw OutputError(file_.string() + ": the CSV would exceed --max-csv-bytes " +
                      std::to_string(max_bytes_) + " bytes");
  errno = 0;
  out_.write(s.data(), static_cast<std::streamsize>(s.size()));
  if (!out_) fail_write(file_, errno);
  bytes_ += s.size();
}

void CsvWriter::write(double t, const Measurement& m, const ControllerReply& out,
                      const TruthSample& truth, double push_scale) {
  char buf[64];
  line_.clear();
  auto put_value = [&](double v) {
    std::snprintf(buf, sizeof buf, ",%.7g", v);
    line_ += buf;
  };
  std::snprintf(buf, sizeof buf, "%.4f", t);
  line_ += buf;
  for (int j = 0; j < 7; ++j) put_value(m.q[j]);
  for (int j = 0; j < 7; ++j) put_value(m.qd[j]);
  for (int j = 0; j < 7; ++j) put_value(out.tau[j]);
  for (int j = 0; j < 7; ++j) put_value(out.residual[j]);
  for (int j = 0; j < 7; ++j) put_value(out.tau_ext_estimate[j]);
  for (int j = 0; j < 7; ++j) put_value(truth.tau_ext[j]);
  for (std::size_t i = 0; i < layout_.size(); ++i) {
    const fw::TaskSpec& spec = layout_.specs[i];
    if (spec.kind == fw::TaskKind::kForce) {
      put_value(truth.task_error[i][0]);
    } else {
      for (int c = 0; c < 3; ++c)
        if (spec.axes & (1u << c)) put_value(truth.task_error[i][c]);
    }
  }
  put_value(truth.quat.w());
  put_value(truth.quat.x());
  put_value(truth.quat.y());
  put_value(truth.quat.z());
  put_value(m.tip_force[0]);
  put_value(m.tip_force[1]);
  put_value(m.tip_force[2]);
  put_value(push_scale);
  put_value(out.fallback_blend);
  std::snprintf(buf, sizeof buf, ",%d,%u\n", static_cast<int>(out.mode), out.status.bits);
  line_ += buf;
  put(line_);
  ++rows_;
}

void CsvWriter::close() {
  errno = 0;
  out_.flush();
  if (!out_) fail_write(file_, errno);
  out_.close();
  if (out_.fail()) fail_write(file_, errno);
}

json make_summary(const SummaryInput& in) {
  const Scenario& sc = in.sc;
  const RunStatistics& st = in.stats;
  const std::vector<Window>& windows = st.windows();
  const std::size_t nw = windows.size();
  json s;
  s["scenario"] = sc.name;
  s["file"] = sc.file.string();
  s["description"] = sc.description;
  s["stack"] = stack_name(sc.stack);
  s["observer_compensation"] = in.ro.observer;
  s["duration"] = in.duration;
  s["dt"] = in.dt;
  const PlantOptions& po = in.plant;
  s["plant"] = {{"mass_scale", po.mismatch.mass_scale},
                {"inertia_scale", po.mismatch.inertia_scale},
                {"viscous_friction", to_json(po.mismatch.viscous)},
                {"coulomb_friction", to_json(po.mismatch.coulomb)},
                {"platform",
                 {{"enabled", po.platform.enabled},
                  {"top_center", to_json(po.platform.top_center)},
                  {"stiffness", po.platform.stiffness},
                  {"damping", po.platform.damping},
                  {"friction", po.platform.friction}}}};
  s["plant"]["link_mass_scale"] = to_json(po.mismatch.link_mass_scale);
  {  // The plant's sensors (plant.sensor) and the model the controller was told (sensing).
    const SensorOptions& se = po.sensor;
    json glitches = json::array();
    for (const SensorGlitch& g : se.glitches)
      glitches.push_back({{"time", g.time},
                          {"joint", g.joint},
                          {"channel", g.velocity ? "qd" : "q"},
                          {"size", g.size}});
    s["plant"]["sensor"] = {{"encoder_counts_per_rev", se.encoder_counts_per_rev},
                            {"q_noise", se.q_noise},
                            {"qd_noise", se.qd_noise},
                            {"delay_cycles", se.delay_cycles},
                            {"force_noise", se.force_noise},
                            {"force_bias", to_json(se.force_bias)},
                            {"glitches", glitches},
                            {"seed", se.seed}};
    s["sensing"] = {{"plausibility", sc.sensing.plausibility},
                    {"encoder_counts_per_rev", sc.sensing.encoder_counts_per_rev},
                    {"q_noise", sc.sensing.q_noise},
                    {"qd_noise", sc.sensing.qd_noise},
                    {"tare_force_at_start", sc.sensing.tare_force_at_start},
                    {"estimator", sc.sensing.estimator},
                    {"estimator_process_scale", sc.sensing.estimator_process_scale},
                    {"estimator_position", sc.sensing.estimator_position}};
    s["loop_design"] = {{"shaping", sc.loop.shaping},
                        {"inertia_margin", sc.loop.inertia_margin},
                        {"delay_cycles", sc.loop.delay_cycles}};
    json impacts = json::array();
    for (const Impactor& m : po.impactors)
      impacts.push_back({{"link", m.link},
                         {"point", to_json(m.point)},
                         {"direction", to_json(m.direction)},
                         {"speed", m.speed},
                         {"mass", m.mass},
                         {"radius", m.radius},
                         {"time", m.time},
                         {"stiffness", m.stiffness},
                         {"damping", m.damping},
                         {"push_time", m.push_time},
                         {"hold_time", m.hold_time}});
    s["impacts"] = impacts;
  }
  json jw = json::array();
  for (const Window& w : windows) {
    json seg = json::array();
    for (const auto& [a, b] : w.seg) seg.push_back({a, b});
    jw.push_back({{"name", w.name}, {"segments", seg}});
  }
  s["windows"] = jw;
  json ji = json::array();
  for (const Interval& i : sc.intervals)
    ji.push_back({{"name", i.name}, {"start", i.start}, {"end", i.end}});
  s["intervals"] = ji;
  json jp = json::array();
  for (const Push& p : sc.pushes)
    jp.push_back({{"interval", p.interval},
                  {"link", p.link},
                  {"point", to_json(p.point)},
                  {"force", to_json(p.force)},
                  {"start", p.t_start},
                  {"end", p.t_end},
                  {"ramp", p.ramp},
                  {"in_run", p.t_start < in.duration}});
  s["pushes"] = jp;

  // Force tasks: one block per task (tasks[i].force); "force" = the first one.
  json force_first;
  json jt = json::array();
  for (std::size_t i = 0; i < in.layout.size(); ++i) {
    const fw::TaskSpec& spec = in.layout.specs[i];
    json t;
    t["index"] = i;
    t["level"] = spec.level + 1;
    t["kind"] = sc.tasks[i].kind;
    t["point"] = sc.tasks[i].point;
    t["label"] = sc.tasks[i].label;
    t["unit"] = spec.kind == fw::TaskKind::kForce         ? "N"
                : spec.kind == fw::TaskKind::kOrientation ? "1"
                                                          : "m";
    t["axes"] = axes_text(spec.axes);
    if (spec.kind == fw::TaskKind::kPosition) t["target"] = to_json(in.layout.targets[i].x_d);
    json tw;
    for (std::size_t w = 0; w < nw; ++w) {
      const Stat& x = st.task()[i][w];
      tw[windows[w].name] = {{"rms", opt(x.rms())}, {"max", opt(x.maximum())}, {"n", x.n}};
    }
    t["windows"] = tw;
    for (const ForceTrack& f : st.force()) {
      if (f.task != i) continue;
      t["force"] = {{"task", i},
                    {"axis", axes_text(spec.axes)},
                    {"f_d", f.f_d},
                    {"contact_time", opt(st.contact_time())},
                    {"settle_time_0p1N", opt(f.settle_time)},
                    {"final_error", opt(f.final_error)}};
      if (force_first.is_null()) force_first = t["force"];
    }
    jt.push_back(t);
  }
  s["tasks"] = jt;
  if (!force_first.is_null()) s["force"] = force_first;

  json ow;
  for (std::size_t w = 0; w < nw; ++w)
    ow[windows[w].name] = {{"rms_error", opt(st.observer_error()[w].rms())},
                           {"rms_true", opt(st.observer_true()[w].rms())},
                           {"max_true", opt(st.observer_true()[w].maximum())},
                           {"rms_contact_torque", opt(st.contact_torque()[w].rms())},
                           {"n", st.observer_error()[w].n}};
  s["observer"] = {
      {"gain", sc.observer_gain}, {"discretization", sc.discretization}, {"windows", ow}};
  json nd;
  for (std::size_t w = 0; w < nw; ++w)
    nd[windows[w].name] = {{"max_deviation", opt(st.q_deviation()[w].maximum())},
                           {"rms_deviation", opt(st.q_deviation()[w].rms())},
                           {"n", st.q_deviation()[w].n}};
  s["null_space"] = {{"q_d", to_json(in.q_d)},
                     {"q_final", to_json(in.q_final)},
                     {"q_final_minus_q_d", to_json(Vec7(in.q_final - in.q_d))},
                     {"windows", nd}};
  json ev = json::object();
  for (const auto& [name, e] : st.flags())
    ev[name] = {{"cycles", e.cycles}, {"first_time", e.first_time}};
  json mc = json::array();
  for (const auto& [t, mode] : st.mode_changes())
    mc.push_back({{"t", t}, {"mode", mode_name(mode)}});
  s["safety"] = {{"events", ev}, {"mode_changes", mc}};
  if (const auto& pk = st.peak_velocity())
    s["safety"]["peak_velocity"] = {
        {"ratio_to_limit", pk->ratio}, {"joint", pk->joint}, {"t", pk->t}};

  // What the run amounts to: "non_finite" (stopped), "safe_hold", "fallback" or "ok".
  json result;
  auto event = [](const std::optional<EventCount>& e) {
    return e ? json{{"first_time", e->first_time}, {"cycles", e->cycles}} : json(nullptr);
  };
  result["status"] = in.non_finite    ? "non_finite"
                     : in.bus_fault   ? "bus_fault"
                     : in.plant_limit ? "plant_limit"
                     : st.safe_hold() ? "safe_hold"
                     : st.fallback()  ? "fallback"
                                      : "ok";
  result["complete"] =
      in.steps_run == in.steps_planned && !in.non_finite && !in.bus_fault && !in.plant_limit;
  result["steps"] = in.steps_run;
  result["steps_planned"] = in.steps_planned;
  result["samples"] = st.samples();
  result["non_finite"] = in.non_finite ? json{{"step", in.non_finite->step},
                                              {"t", in.non_finite->t},
                                              {"what", in.non_finite->what}}
                                       : json(nullptr);
  result["bus_fault"] = in.bus_fault ? json{{"step", in.bus_fault->step},
                                            {"t", in.bus_fault->t},
                                            {"what", in.bus_fault->what}}
                                     : json(nullptr);
  result["plant_limit"] = in.plant_limit ? json{{"step", in.plant_limit->step},
                                                {"t", in.plant_limit->t},
                                                {"what", in.plant_limit->what}}
                                         : json(nullptr);
  result["safe_hold"] = event(st.safe_hold());
  result["fallback"] = event(st.fallback());
  s["result"] = result;
  if (in.csv)
    s["csv"] = {{"file", in.csv->file().filename().string()},
                {"rows", in.csv->rows()},
                {"bytes", in.csv->bytes()}};
  s["transport"] = in.ro.transport;
  // The drives' torque object; only the canopen transport quantizes the torque.
  s["torque_object"] = in.ro.transport == "canopen" ? json(in.ro.torque_object) : json(nullptr);
  s["bus_layout"] = in.ro.transport == "canopen" ? json(in.ro.bus_layout) : json(nullptr);
  s["wall_time_s"] = in.wall_time_s;
  return s;
}

double parse_number(const char* opt, const std::string& v, double lo, double hi, bool lo_open,
                    const char* unit) {
  const std::string u = *unit ? std::string(" ") + unit : std::string();
  const std::string range = "expected a number " + std::string(lo_open ? "> " : ">= ") +
                            num_text(lo) + u + " and <= " + num_text(hi) + u;
  char* end = nullptr;
  errno = 0;
  const double d = v.empty() ? std::nan("") : std::strtod(v.c_str(), &end);
  const bool parsed = !v.empty() && end != v.c_str() && *end == '\0' && std::isfinite(d);
  if (!parsed || (lo_open ? !(d > lo) : !(d >= lo)) || !(d <= hi))
    throw std::invalid_argument(std::string(opt) + ": " + range + ", got '" + v.substr(0, 40) + "'");
  return d;
}

unsigned long long parse_count(const char* opt, const std::string& v, unsigned long long lo,
                               unsigned long long hi) {
  const std::string range =
      "expected a whole number from " + std::to_string(lo) + " to " + std::to_string(hi);
  if (v.empty() || v.size() > 20 || v.find_first_not_of("0123456789") != std::string::npos)
    throw std::invalid_argument(std::string(opt) + ": " + range + ", got '" + v.substr(0, 40) +
                                "'");
  errno = 0;
  const unsigned long long n = std::strtoull(v.c_str(), nullptr, 10);
  if (n < lo || n > hi || errno == ERANGE)
    throw std::invalid_argument(std::string(opt) + ": " + range + ", got '" + v + "'");
  return n;
}

void write_text_file(const std::filesystem::path& file, const std::string& text) {
  errno = 0;
  std::ofstream f(file, std::ios::binary | std::ios::trunc);
  if (!f) fail_write(file, errno);
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  f.flush();
  if (!f) fail_write(file, errno);
  f.close();
  if (f.fail()) fail_write(file, errno);
}

void make_output_dir(const std::filesystem::path& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    throw OutputError("cannot create the output folder " + dir.string() + ": " + ec.message());
  if (!std::filesystem::is_directory(dir, ec))
    throw OutputError("cannot create the output folder " + dir.string() + ": not a directory");
}

namespace {
// A shell word in single quotes (a quote inside becomes '\'').
std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
}  // namespace

void run_plots(const std::filesystem::path& run_dir) {
  const std::string cmd =
      "/usr/bin/python3 " +
      shell_quote((source_dir() / "sim_host" / "plot" / "plot_run.py").string()) + " " +
      shell_quote(run_dir.string());
  if (std::system(cmd.c_str()) != 0)
    throw OutputError("plotting failed (" + cmd + "); --no-plots skips the plots");
}

}  // namespace lwrctl::sim
