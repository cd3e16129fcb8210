#include "lwrctl/sim/scenario.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <regex>

namespace lwrctl::sim {
namespace {

using nlohmann::json;

class Reader {
 public:
  explicit Reader(std::filesystem::path f) : file_(std::move(f)) {}
  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw ScenarioError(file_.string() + ": field '" + field + "': " + what);
  }
  const json& req(const json& j, const std::string& key, const std::string& where) const {
    if (!j.is_object()) fail(where.empty() ? "(top level)" : where, "expected an object");
    if (!j.contains(key)) fail(join(where, key), "missing");
    return j.at(key);
  }
  static std::string join(const std::string& where, const std::string& key) {
    return where.empty() ? key : where + "." + key;
  }
  // A number, or text "pi/6", "-pi/2", "2*pi/3", "-0.5*pi".
  double num(const json& j, const std::string& field) const {
    if (j.is_number()) {
      const double v = j.get<double>();
      if (!std::isfinite(v)) fail(field, "not finite");
      return v;
    }
    if (j.is_string()) {
      static const std::regex re(R"(^\s*([+-]?)\s*(?:(\d+(?:\.\d*)?)\s*\*\s*)?pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$)");
      std::smatch m;
      const std::string s = j.get<std::string>();
      // libstdc++'s std::regex recurses per character: a long text overflows the stack
      // (a crash, not an error). Angles like "-2.5*pi/3" are short.
      if (s.size() > 64) fail(field, "expected a number or a multiple of pi like \"pi/6\", got a text of " +
                                         std::to_string(s.size()) + " characters");
      if (std::regex_match(s, m, re)) {
        double v = std::numbers::pi;
        if (m[2].matched) v *= std::stod(m[2].str());
        if (m[3].matched) v /= std::stod(m[3].str());
        return m[1].str() == "-" ? -v : v;
      }
      fail(field, "expected a number or a multiple of pi like \"pi/6\", got \"" + s + "\"");
    }
    fail(field, "expected a number");
  }
  double num(const json& j, const std::string& key, const std::string& where, double def) const {
    if (!j.contains(key)) return def;
    return num(j.at(key), join(where, key));
  }
  double positive(const json& j, const std::string& key, const std::string& where, double def) const {
    const double v = num(j, key, where, def);
    if (!(v > 0)) fail(join(where, key), "must be positive");
    return v;
  }
  double nonneg(const json& j, const std::string& key, const std::string& where, double def) const {
    const double v = num(j, key, where, def);
    if (v < 0) fail(join(where, key), "must not be negative");
    return v;
  }
  // A whole number in [lo, hi] (counts, seeds): checked before the cast, since a cast
  // of 0.5 to 0 or of 1e30 to int is a wrong value or undefined behaviour, not an error.
  long long integer(const json& j, const std::string& key, const std::string& where, long long def, long long lo,
                    long long hi) const {
    if (!j.contains(key)) return def;
    const double v = num(j.at(key), join(where, key));
    if (v != std::floor(v) || v < static_cast<double>(lo) || v > static_cast<double>(hi))
      fail(join(where, key), "expected a whole number from " + std::to_string(lo) + " to " + std::to_string(hi));
    return static_cast<long long>(v);
  }
  template <int N>
  Eigen::Matrix<double, N, 1> vec(const json& j, const std::string& field) const {
    if (j.is_number() || j.is_string()) {  // a scalar broadcasts
      return Eigen::Matrix<double, N, 1>::Constant(num(j, field));
    }
    if (!j.is_array() || j.size() != static_cast<std::size_t>(N))
      fail(field, "expected an array of " + std::to_string(N) + " numbers");
    Eigen::Matrix<double, N, 1> v;
    for (int i = 0; i < N; ++i)
      v[i] = num(j[static_cast<std::size_t>(i)], field + "[" + std::to_string(i) + "]");
    return v;
  }
  template <int N>
  Eigen::Matrix<double, N, 1> vec(const json& j, const std::string& key, const std::string& where,
                                  const Eigen::Matrix<double, N, 1>& def) const {
    if (!j.contains(key)) return def;
    return vec<N>(j.at(key), join(where, key));
  }
  bool boolean(const json& j, const std::string& key, const std::string& where, bool def) const {
    if (!j.contains(key)) return def;
    if (!j.at(key).is_boolean()) fail(join(where, key), "expected true or false");
    return j.at(key).get<bool>();
  }
  std::string text(const json& j, const std::string& key, const std::string& where,
                   const std::optional<std::string>& def = std::nullopt) const {
    if (!j.contains(key)) {
      if (def) return *def;
      fail(join(where, key), "missing");
    }
    if (!j.at(key).is_string()) fail(join(where, key), "expected a text");
    return j.at(key).get<std::string>();
  }
  void only(const json& j, const std::string& where, std::initializer_list<const char*> keys) const {
    if (!j.is_object()) fail(where.empty() ? "(top level)" : where, "expected an object");
    for (const auto& [k, v] : j.items()) {
      bool ok = false;
      for (const char* a : keys) ok = ok || k == a;
      if (!ok) fail(join(where, k), "unknown field (typo?)");
    }
  }

 private:
  std::filesystem::path file_;
};

struct ExpectedTask {
  const char* kind;
  const char* point;
};

std::vector<ExpectedTask> expected_tasks(StackKind s) {
  switch (s) {
    case StackKind::kCaseI: return {{"force", "tool_tip"}, {"position", "tool_tip"}, {"position", "wrist"}};
    case StackKind::kCaseII: return {{"orientation", "tool_tip"}, {"position", "wrist"}, {"position", "tool_tip"}};
    case StackKind::kCaseIII: return {{"position", "tool_tip"}, {"position", "wrist"}};
  }
  return {};
}

}  // namespace

const char* stack_name(StackKind s) {
  switch (s) {
    case StackKind::kCaseI: return "CaseI";
    case StackKind::kCaseII: return "CaseII";
    case StackKind::kCaseIII: return "CaseIII";
  }
  return "?";
}

std::filesystem::path scenario_path(const std::string& name) {
  std::filesystem::path p(name);
  if (p.has_extension() || p.has_parent_path()) return p;
  return source_dir() / "sim_host" / "scenarios" / (name + ".json");
}

Scenario load_scenario(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw ScenarioError(file.string() + ": cannot open the scenario file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {  // syntax errors, and numbers like 1e400 (out_of_range)
    throw ScenarioError(file.string() + ": not valid JSON: " + e.what());
  }
  const Reader r(file);
  r.only(j, "", {"name", "description", "stack", "duration", "dt", "q0", "qd0", "tasks", "null_space",
                 "observer", "fallback", "plant", "platform", "pushes", "intervals", "robot", "csv_every",
                 "comment"});
  Scenario s;
  s.file = file;
  s.name = r.text(j, "name", "", file.stem().string());
  s.description = r.text(j, "description", "", std::string());
  const std::string stack = r.text(j, "stack", "");
  if (stack == "CaseI") s.stack = StackKind::kCaseI;
  else if (stack == "CaseII") s.stack = StackKind::kCaseII;
  else if (stack == "CaseIII") s.stack = StackKind::kCaseIII;
  else r.fail("stack", "expected \"CaseI\", \"CaseII\" or \"CaseIII\", got \"" + stack + "\"");
  s.duration = r.positive(j, "duration", "", 10);
  s.dt = r.positive(j, "dt", "", 1e-3);
  if (s.dt > 0.01) r.fail("dt", "at most 0.01 s");
  s.plant.dt = s.dt;
  s.q0 = r.vec<7>(r.req(j, "q0", ""), "q0");
  s.qd0 = r.vec<7>(j, "qd0", "", Vec7::Zero());
  if (s.duration < s.dt) r.fail("duration", "shorter than one step dt");
  s.csv_every = static_cast<int>(r.integer(j, "csv_every", "", 2, 1, 1000000));
  s.robot_file = j.contains("robot") ? source_dir() / r.text(j, "robot", "") : default_description_path();
  if (!std::filesystem::is_regular_file(s.robot_file))
    r.fail("robot", "no such robot parameter file: " + s.robot_file.string());

  // Tasks, in the stack's flat order (firmware/include/lwrctl/firmware/task_stack.hpp).
  const json& tasks = r.req(j, "tasks", "");
  const auto expected = expected_tasks(s.stack);
  if (!tasks.is_array() || tasks.size() != expected.size())
    r.fail("tasks", "expected an array of " + std::to_string(expected.size()) + " tasks for " + stack);
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const std::string w = "tasks[" + std::to_string(i) + "]";
    const json& t = tasks[i];
    r.only(t, w, {"kind", "point", "label", "x_d", "kp", "kd", "f_d", "kf_p", "kf_i", "kf_d",
                  "integral_limit", "comment"});
    TaskScenario ts;
    ts.kind = r.text(t, "kind", w);
    ts.point = r.text(t, "point", w, std::string(expected[i].point));
    if (ts.kind != expected[i].kind)
      r.fail(w + ".kind", std::string("expected \"") + expected[i].kind + "\" for " + stack + ", got \"" +
                              ts.kind + "\"");
    if (ts.point != expected[i].point)
      r.fail(w + ".point", std::string("expected \"") + expected[i].point + "\" for " + stack);
    ts.label = r.text(t, "label", w, ts.kind + " " + ts.point);
    if (ts.kind == "force") {
      ts.f_d = r.num(r.req(t, "f_d", w), w + ".f_d");
      ts.kf_p = r.nonneg(t, "kf_p", w, 0.08);
      ts.kf_i = r.nonneg(t, "kf_i", w, 0.5);
      ts.kf_d = r.nonneg(t, "kf_d", w, 40);
      ts.integral_limit = r.nonneg(t, "integral_limit", w, 20);
    } else {
      ts.kp = r.vec<3>(t, "kp", w, Vec3::Constant(ts.kind == "orientation" ? 400 : 625));
      ts.kd = r.vec<3>(t, "kd", w, Vec3::Constant(ts.kind == "orientation" ? 40 : 50));
      if ((ts.kp.array() < 0).any()) r.fail(w + ".kp", "must not be negative");
      if ((ts.kd.array() < 0).any()) r.fail(w + ".kd", "must not be negative");
      if (t.contains("x_d")) {
        if (ts.kind != "position") r.fail(w + ".x_d", "only position tasks take x_d");
        if (t.at("x_d").is_string() && t.at("x_d").get<std::string>() == "hold") {
          ts.hold = true;
        } else {
          ts.hold = false;
          ts.x_d = r.vec<3>(t.at("x_d"), w + ".x_d");
        }
      }
    }
    s.tasks.push_back(ts);
  }

  if (j.contains("null_space")) {
    const json& n = j.at("null_space");
    r.only(n, "null_space", {"q_d", "stiffness", "damping", "comment"});
    if (n.contains("q_d")) s.null_q_d = r.vec<7>(n.at("q_d"), "null_space.q_d");
    s.null_stiffness = r.vec<7>(n, "stiffness", "null_space", s.null_stiffness);
    s.null_damping = r.vec<7>(n, "damping", "null_space", s.null_damping);
    if ((s.null_stiffness.array() < 0).any()) r.fail("null_space.stiffness", "must not be negative");
    if ((s.null_damping.array() < 0).any()) r.fail("null_space.damping", "must not be negative");
  }
  if (j.contains("observer")) {
    const json& o = j.at("observer");
    r.only(o, "observer", {"gain", "discretization", "comment"});
    s.observer_gain = r.positive(o, "gain", "observer", s.observer_gain);
    s.discretization = r.text(o, "discretization", "observer", s.discretization);
    if (s.discretization != "trapezoid" && s.discretization != "euler")
      r.fail("observer.discretization", "expected \"trapezoid\" or \"euler\"");
  }
  if (j.contains("fallback")) {
    const json& f = j.at("fallback");
    r.only(f, "fallback", {"enabled", "tau_ext_limit", "comment"});
    s.fallback_enabled = r.boolean(f, "enabled", "fallback", true);
    s.fallback_limit = r.positive(f, "tau_ext_limit", "fallback", s.fallback_limit);
  }
  if (j.contains("plant")) {
    const json& p = j.at("plant");
    r.only(p, "plant", {"mass_scale", "inertia_scale", "viscous_friction", "coulomb_friction",
                        "solver_iterations", "tool_radius", "sensor", "comment"});
    s.plant.mismatch.mass_scale = r.positive(p, "mass_scale", "plant", 1);
    s.plant.mismatch.inertia_scale = r.positive(p, "inertia_scale", "plant", 1);
    s.plant.mismatch.viscous = r.vec<7>(p, "viscous_friction", "plant", Vec7::Zero());
    s.plant.mismatch.coulomb = r.vec<7>(p, "coulomb_friction", "plant", Vec7::Zero());
    if ((s.plant.mismatch.viscous.array() < 0).any()) r.fail("plant.viscous_friction", "must not be negative");
    if ((s.plant.mismatch.coulomb.array() < 0).any()) r.fail("plant.coulomb_friction", "must not be negative");
    s.plant.solver_iterations = static_cast<int>(r.integer(p, "solver_iterations", "plant", 50, 1, 100000));
    s.plant.tool_radius = r.positive(p, "tool_radius", "plant", 0.005);
    if (p.contains("sensor")) {
      const json& se = p.at("sensor");
      r.only(se, "plant.sensor", {"encoder_counts_per_rev", "q_noise", "qd_noise", "one_cycle_delay",
                                  "force_noise", "seed", "comment"});
      s.plant.sensor.encoder_counts_per_rev = r.nonneg(se, "encoder_counts_per_rev", "plant.sensor", 0);
      s.plant.sensor.q_noise = r.nonneg(se, "q_noise", "plant.sensor", 0);
      s.plant.sensor.qd_noise = r.nonneg(se, "qd_noise", "plant.sensor", 0);
      s.plant.sensor.force_noise = r.nonneg(se, "force_noise", "plant.sensor", 0);
      s.plant.sensor.one_cycle_delay = r.boolean(se, "one_cycle_delay", "plant.sensor", false);
      // Seeds up to 2^53: every whole number a JSON double holds exactly.
      s.plant.sensor.seed = static_cast<std::uint64_t>(r.integer(se, "seed", "plant.sensor", 1, 0, 1LL << 53));
    }
  }
  if (j.contains("platform")) {
    const json& p = j.at("platform");
    r.only(p, "platform", {"enabled", "gap_below_tip", "top_center", "half_extents", "stiffness",
                           "damping", "friction", "comment"});
    auto& pl = s.plant.platform;
    pl.enabled = r.boolean(p, "enabled", "platform", true);
    if (p.contains("gap_below_tip") && p.contains("top_center"))
      r.fail("platform.top_center", "give either gap_below_tip or top_center, not both");
    if (p.contains("gap_below_tip")) s.platform_gap_below_tip = r.num(p.at("gap_below_tip"), "platform.gap_below_tip");
    else pl.top_center = r.vec<3>(r.req(p, "top_center", "platform"), "platform.top_center");
    pl.half_extents = r.vec<3>(p, "half_extents", "platform", pl.half_extents);
    if ((pl.half_extents.array() <= 0).any()) r.fail("platform.half_extents", "must be positive");
    pl.stiffness = r.positive(p, "stiffness", "platform", pl.stiffness);
    pl.damping = r.nonneg(p, "damping", "platform", pl.damping);
    pl.friction = r.nonneg(p, "friction", "platform", pl.friction);
  }
  if (j.contains("pushes")) {
    const json& ps = j.at("pushes");
    if (!ps.is_array()) r.fail("pushes", "expected an array");
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const std::string w = "pushes[" + std::to_string(i) + "]";
      r.only(ps[i], w, {"interval", "link", "point", "force", "start", "end", "ramp", "comment"});
      Push p;
      p.interval = r.text(ps[i], "interval", w);
      const double link = r.num(r.req(ps[i], "link", w), w + ".link");
      if (link != std::floor(link) || link < 1 || link > 7) r.fail(w + ".link", "expected an integer 1..7");
      p.link = static_cast<int>(link);
      p.point = r.vec<3>(ps[i], "point", w, Vec3::Zero());
      p.force = r.vec<3>(r.req(ps[i], "force", w), w + ".force");
      p.t_start = r.num(r.req(ps[i], "start", w), w + ".start");
      p.t_end = r.num(r.req(ps[i], "end", w), w + ".end");
      p.ramp = r.nonneg(ps[i], "ramp", w, 0.2);
      if (!(p.t_end > p.t_start)) r.fail(w + ".end", "must be after start");
      if (2 * p.ramp > p.t_end - p.t_start) r.fail(w + ".ramp", "two ramps do not fit between start and end");
      s.pushes.push_back(p);
    }
  }
  if (j.contains("intervals")) {
    const json& is = j.at("intervals");
    if (!is.is_array()) r.fail("intervals", "expected an array");
    for (std::size_t i = 0; i < is.size(); ++i) {
      const std::string w = "intervals[" + std::to_string(i) + "]";
      r.only(is[i], w, {"name", "start", "end", "comment"});
      Interval iv;
      iv.name = r.text(is[i], "name", w);
      iv.start = r.num(r.req(is[i], "start", w), w + ".start");
      iv.end = r.num(r.req(is[i], "end", w), w + ".end");
      if (!(iv.end > iv.start)) r.fail(w + ".end", "must be after start");
      s.intervals.push_back(iv);
    }
  }
  return s;
}

}  // namespace lwrctl::sim
