#include "lwrctl/sim/scenario.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <regex>
#include <set>
#include <system_error>

namespace lwrctl::sim {
namespace {

using nlohmann::json;

std::string num_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

std::string range_text(double lo, double hi, const std::string& unit) {
  std::string t = "[";
  t += num_text(lo);
  t += ", ";
  t += num_text(hi);
  t += "]";
  if (!unit.empty()) t.append(" ").append(unit);
  return t;
}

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
      static const std::regex re(
          R"(^\s*([+-]?)\s*(?:(\d+(?:\.\d*)?)\s*\*\s*)?pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$)");
      std::smatch m;
      const std::string s = j.get<std::string>();
      // libstdc++'s std::regex recurses per character: a long text overflows the stack
      // (a crash, not an error). Angles like "-2.5*pi/3" are short.
      if (s.size() > 64)
        fail(field, "expected a number or a multiple of pi like \"pi/6\", got a text of " +
                        std::to_string(s.size()) + " characters");
      if (std::regex_match(s, m, re)) {
        double v = std::numbers::pi;
        if (m[2].matched) v *= std::stod(m[2].str());
        if (m[3].matched) v /= std::stod(m[3].str());
        if (!std::isfinite(v)) fail(field, "not finite: \"" + s + "\"");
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
  void check_range(double v, const std::string& field, double lo, double hi,
                   const std::string& unit, const std::string& note = "") const {
    if (!(v >= lo && v <= hi))
      fail(field, num_text(v) + (unit.empty() ? "" : " " + unit) +
                      " is outside the accepted range " + range_text(lo, hi, unit) +
                      (note.empty() ? "" : " (" + note + ")"));
  }
  // A number in [lo, hi].
  double ranged(const json& j, const std::string& key, const std::string& where, double def,
                double lo, double hi, const std::string& unit) const {
    const double v = num(j, key, where, def);
    check_range(v, join(where, key), lo, hi, unit);
    return v;
  }
  double positive(const json& j, const std::string& key, const std::string& where,
                  double def) const {
    const double v = num(j, key, where, def);
    if (!(v > 0)) fail(join(where, key), "must be positive, got " + num_text(v));
    return v;
  }
  double nonneg(const json& j, const std::string& key, const std::string& where, double def) const {
    const double v = num(j, key, where, def);
    if (v < 0) fail(join(where, key), "must not be negative, got " + num_text(v));
    return v;
  }
  // A whole number in [lo, hi] (counts, seeds): checked before the cast, since a cast
  // of 0.5 to 0 or of 1e30 to int is a wrong value or undefined behaviour, not an error.
  long long integer(const json& j, const std::string& key, const std::string& where, long long def,
                    long long lo, long long hi) const {
    if (!j.contains(key)) return def;
    const double v = num(j.at(key), join(where, key));
    if (v != std::floor(v) || v < static_cast<double>(lo) || v > static_cast<double>(hi))
      fail(join(where, key), "expected a whole number from " + std::to_string(lo) + " to " +
                                 std::to_string(hi) + ", got " + num_text(v));
    return static_cast<long long>(v);
  }
  // An array of N numbers; a single number broadcasts when `broadcast`.
  template <int N>
  Eigen::Matrix<double, N, 1> vec(const json& j, const std::string& field,
                                  bool broadcast = true) const {
    if (broadcast && (j.is_number() || j.is_string())) {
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
  // Every component in [lo, hi].
  template <int N>
  void check_range(const Eigen::Matrix<double, N, 1>& v, const std::string& field, double lo,
                   double hi, const std::string& unit, const std::string& note = "") const {
    for (int i = 0; i < N; ++i)
      check_range(v[i], field + "[" + std::to_string(i) + "]", lo, hi, unit, note);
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
  void only(const json& j, const std::string& where,
            std::initializer_list<const char*> keys) const {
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

// JSON with every object's keys unique: nlohmann's parser keeps the last of two equal
// keys, which would silently drop the first value.
json parse_unique_keys(std::istream& in, const std::filesystem::path& file) {
  struct Frame {
    bool array = false;
    std::size_t index = 0;  // array: index of the current element
    std::set<std::string> keys;
    std::string key;  // object: the current key
  };
  std::vector<Frame> st;
  auto element_done = [&] {
    if (!st.empty() && st.back().array) ++st.back().index;
  };
  auto path = [&](const std::string& last) {
    std::string p;
    for (std::size_t i = 0; i + 1 < st.size() || (i < st.size() && st[i].array); ++i) {
      if (st[i].array)
        p += "[" + std::to_string(st[i].index) + "]";
      else
        p += (p.empty() ? "" : ".") + st[i].key;
    }
    return p + (p.empty() ? "" : ".") + last;
  };
  json::parser_callback_t cb = [&](int, json::parse_event_t ev, json& parsed) {
    switch (ev) {
      case json::parse_event_t::object_start:
        st.push_back(Frame{});
        break;
      case json::parse_event_t::array_start:
        st.push_back(Frame{true, 0, {}, {}});
        break;
      case json::parse_event_t::key: {
        const std::string k = parsed.get<std::string>();
        if (!st.back().keys.insert(k).second)
          throw ScenarioError(file.string() + ": field '" + path(k) +
                              "': given twice (a JSON key must be unique)");
        st.back().key = k;
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        st.pop_back();
        element_done();
        break;
      case json::parse_event_t::value:
        element_done();
        break;
    }
    return true;
  };
  return json::parse(in, cb);
}

struct ExpectedTask {
  const char* kind;
  const char* point;
};

std::vector<ExpectedTask> expected_tasks(StackKind s) {
  switch (s) {
    case StackKind::kCaseI:
      return {{"force", "tool_tip"}, {"position", "tool_tip"}, {"position", "wrist"}};
    case StackKind::kCaseII:
      return {{"orientation", "tool_tip"}, {"position", "wrist"}, {"position", "tool_tip"}};
    case StackKind::kCaseIII:
      return {{"position", "tool_tip"}, {"position", "wrist"}};
  }
  return {};
}

// Scenario and interval names become folder names and window names: one plain path
// component, nothing a shell or a path would interpret.
bool plain_name(const std::string& s, std::size_t max_len) {
  if (s.empty() || s.size() > max_len) return false;
  if (!std::isalnum(static_cast<unsigned char>(s[0]))) return false;
  for (const char c : s)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.')
      return false;
  return true;
}

// Accepted ranges (docs/results.md, "Scenario files").
constexpr double kDtMin = 1e-5, kDtMax = 0.01;             // s
constexpr double kForceMax = 200;                          // |f_d| [N]
constexpr double kTargetMax = 1.5;                         // |x_d| [m]
constexpr double kMassScaleMin = 0.25, kMassScaleMax = 4;  // plant mismatch
constexpr double kFrictionMax = 100;                       // N m s/rad, N m
constexpr double kToolRadiusMax = 0.05;                    // m
constexpr double kEncoderMin = 1000, kEncoderMax = 1e12;   // counts per revolution
constexpr double kQNoiseMax = 0.05, kQdNoiseMax = 1, kForceNoiseMax = 50;
constexpr double kGapMax = 0.2;           // m
constexpr double kPushForceMax = 1000;    // |F| [N]
constexpr double kPushPointMax = 1;       // per axis [m]
constexpr double kTauExtLimitMax = 1000;  // fallback [N m]
constexpr double kGlitchQMax = 1.0, kGlitchQdMax = 100.0;  // one-sample glitches [rad, rad/s]

}  // namespace

const char* stack_name(StackKind s) {
  switch (s) {
    case StackKind::kCaseI:
      return "CaseI";
    case StackKind::kCaseII:
      return "CaseII";
    case StackKind::kCaseIII:
      return "CaseIII";
  }
  return "?";
}

std::filesystem::path scenario_path(const std::string& name) {
  std::filesystem::path p(name);
  if (p.has_extension() || p.has_parent_path()) return p;
  return source_dir() / "sim_host" / "scenarios" / (name + ".json");
}

Scenario load_scenario(const std::filesystem::path& file) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec))
    throw ScenarioError(file.string() + ": is a folder, expected a scenario file (JSON)");
  std::ifstream in(file);
  if (!in) throw ScenarioError(file.string() + ": cannot open the scenario file");
  json j;
  try {
    j = parse_unique_keys(in, file);
  } catch (const json::exception& e) {  // syntax errors, and numbers like 1e400 (out_of_range)
    throw ScenarioError(file.string() + ": not valid JSON: " + e.what());
  }
  return scenario_from_json(j, file);
}

Scenario scenario_from_json(const json& j, const std::filesystem::path& file) {
  std::error_code ec;
  const Reader r(file);
  r.only(j, "",
         {"name", "description", "stack", "duration", "dt", "q0", "qd0", "tasks", "null_space",
          "observer", "fallback", "plant", "platform", "pushes", "intervals", "robot", "csv_every",
          "collision", "impacts", "sensing", "loop_design", "comment"});
  Scenario s;
  s.file = file;
  s.name = r.text(j, "name", "", file.stem().string());
  if (!plain_name(s.name, 64))
    r.fail("name", std::string(j.contains("name") ? "" : "(default: the file name) ") + "\"" +
                       s.name.substr(0, 80) +
                       "\": expected 1 to 64 letters, digits, '_', '-' or '.', starting with a "
                       "letter or digit "
                       "(it names the output folder)");
  s.description = r.text(j, "description", "", std::string());
  const std::string stack = r.text(j, "stack", "");
  if (stack == "CaseI")
    s.stack = StackKind::kCaseI;
  else if (stack == "CaseII")
    s.stack = StackKind::kCaseII;
  else if (stack == "CaseIII")
    s.stack = StackKind::kCaseIII;
  else
    r.fail("stack", "expected \"CaseI\", \"CaseII\" or \"CaseIII\", got \"" + stack + "\"");
  s.dt = r.positive(j, "dt", "", 1e-3);
  r.check_range(s.dt, "dt", kDtMin, kDtMax, "s");
  s.plant.dt = s.dt;
  s.duration = r.positive(j, "duration", "", 10);
  if (s.duration < s.dt) r.fail("duration", "shorter than one step dt = " + num_text(s.dt) + " s");
  s.csv_every = static_cast<int>(r.integer(j, "csv_every", "", 2, 1, 1000000));

  // The robot: its joint limits bound q0, qd0 and q_d; the platform is placed from its
  // kinematics.
  s.robot_file =
      j.contains("robot") ? source_dir() / r.text(j, "robot", "") : default_description_path();
  if (!std::filesystem::is_regular_file(s.robot_file, ec))
    r.fail("robot", "no such robot parameter file: " + s.robot_file.string());
  RobotDescription robot;
  try {
    robot = load_description(s.robot_file);
  } catch (const std::exception& e) {
    r.fail("robot", std::string("cannot use the robot parameter file: ") + e.what());
  }
  auto check_joints = [&](const Vec7& q, const std::string& field) {
    for (int i = 0; i < 7; ++i)
      r.check_range(
          q[i], field + "[" + std::to_string(i) + "]", robot.q_min[i], robot.q_max[i], "rad",
          "joint " + std::to_string(i + 1) + " limits of " + s.robot_file.filename().string());
  };
  s.q0 = r.vec<7>(r.req(j, "q0", ""), "q0", false);
  check_joints(s.q0, "q0");
  s.qd0 = r.vec<7>(j, "qd0", "", Vec7::Zero());
  for (int i = 0; i < 7; ++i)
    r.check_range(s.qd0[i], "qd0[" + std::to_string(i) + "]", -robot.qd_max[i], robot.qd_max[i],
                  "rad/s", "joint " + std::to_string(i + 1) + " velocity limit");

  // Tasks, in the stack's flat order (firmware/include/lwrctl/firmware/task_stack.hpp).
  const json& tasks = r.req(j, "tasks", "");
  const auto expected = expected_tasks(s.stack);
  if (!tasks.is_array() || tasks.size() != expected.size())
    r.fail("tasks",
           "expected an array of " + std::to_string(expected.size()) + " tasks for " + stack);
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const std::string w = "tasks[" + std::to_string(i) + "]";
    const json& t = tasks[i];
    r.only(t, w,
           {"kind", "point", "label", "x_d", "kp", "kd", "f_d", "kf_p", "kf_i", "kf_d",
            "integral_limit", "comment"});
    TaskScenario ts;
    ts.kind = r.text(t, "kind", w);
    ts.point = r.text(t, "point", w, std::string(expected[i].point));
    if (ts.kind != expected[i].kind)
      r.fail(w + ".kind", std::string("expected \"") + expected[i].kind + "\" for " + stack +
                              ", got \"" + ts.kind + "\"");
    if (ts.point != expected[i].point)
      r.fail(w + ".point", std::string("expected \"") + expected[i].point + "\" for " + stack);
    ts.label = r.text(t, "label", w, ts.kind + " " + ts.point);
    // Fields of another kind of task would be silently ignored: refuse them.
    const bool force = ts.kind == "force";
    for (const char* k : {"f_d", "kf_p", "kf_i", "kf_d", "integral_limit"})
      if (!force && t.contains(k))
        r.fail(w + "." + k,
               "only force tasks take " + std::string(k) + " (task kind: " + ts.kind + ")");
    for (const char* k : {"kp", "kd", "x_d"})
      if (force && t.contains(k))
        r.fail(w + "." + k,
               "a force task takes f_d, kf_p, kf_i, kf_d, integral_limit, not " + std::string(k));
    if (force) {
      ts.f_d = r.num(r.req(t, "f_d", w), w + ".f_d");
      r.check_range(ts.f_d, w + ".f_d", -kForceMax, kForceMax, "N");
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
          if (!(ts.x_d.norm() <= kTargetMax))
            r.fail(w + ".x_d", "|x_d| = " + num_text(ts.x_d.norm()) +
                                   " m is outside the accepted range " +
                                   range_text(0, kTargetMax, "m") +
                                   " (a sphere about the base beyond the reach)");
        }
      }
    }
    s.tasks.push_back(ts);
  }

  if (j.contains("null_space")) {
    const json& n = j.at("null_space");
    r.only(n, "null_space", {"q_d", "stiffness", "damping", "comment"});
    if (n.contains("q_d")) {
      s.null_q_d = r.vec<7>(n.at("q_d"), "null_space.q_d", false);
      check_joints(*s.null_q_d, "null_space.q_d");
    }
    s.null_stiffness = r.vec<7>(n, "stiffness", "null_space", s.null_stiffness);
    s.null_damping = r.vec<7>(n, "damping", "null_space", s.null_damping);
    if ((s.null_stiffness.array() < 0).any())
      r.fail("null_space.stiffness", "must not be negative");
    if ((s.null_damping.array() < 0).any()) r.fail("null_space.damping", "must not be negative");
  }
  if (j.contains("observer")) {
    const json& o = j.at("observer");
    r.only(o, "observer", {"gain", "discretization", "comment"});
    s.discretization = r.text(o, "discretization", "observer", s.discretization);
    if (s.discretization != "trapezoid" && s.discretization != "euler")
      r.fail("observer.discretization", "expected \"trapezoid\" or \"euler\"");
    s.observer_gain = r.positive(o, "gain", "observer", s.observer_gain);
    // The discrete observer pole in [0, 1): K dt <= 1 (Euler: 1 - K dt), <= 2 (trapezoid).
    const bool euler = s.discretization == "euler";
    r.check_range(
        s.observer_gain, "observer.gain", 0, (euler ? 1 : 2) / s.dt, "1/s",
        euler ? "K dt <= 1 for the Euler observer" : "K dt <= 2 for the trapezoidal observer");
  }
  if (j.contains("fallback")) {
    const json& f = j.at("fallback");
    r.only(f, "fallback", {"enabled", "tau_ext_limit", "comment"});
    s.fallback_enabled = r.boolean(f, "enabled", "fallback", true);
    s.fallback_limit = r.positive(f, "tau_ext_limit", "fallback", s.fallback_limit);
    r.check_range(s.fallback_limit, "fallback.tau_ext_limit", 0, kTauExtLimitMax, "N m");
  }
  if (j.contains("plant")) {
    const json& p = j.at("plant");
    r.only(p, "plant",
           {"mass_scale", "link_mass_scale", "inertia_scale", "viscous_friction",
            "coulomb_friction", "solver_iterations", "tool_radius", "sensor", "comment"});
    s.plant.mismatch.mass_scale =
        r.ranged(p, "mass_scale", "plant", 1, kMassScaleMin, kMassScaleMax, "");
    s.plant.mismatch.link_mass_scale = r.vec<7>(p, "link_mass_scale", "plant", Vec7::Ones());
    r.check_range(s.plant.mismatch.link_mass_scale, "plant.link_mass_scale", kMassScaleMin,
                  kMassScaleMax, "");
    for (int k = 0; k < 7; ++k)
      if (s.plant.mismatch.link_mass_scale[k] * s.plant.mismatch.mass_scale < kMassScaleMin ||
          s.plant.mismatch.link_mass_scale[k] * s.plant.mismatch.mass_scale > kMassScaleMax)
        r.fail("plant.link_mass_scale", "times mass_scale must stay in [" +
                                            num_text(kMassScaleMin) + ", " +
                                            num_text(kMassScaleMax) + "]");
    s.plant.mismatch.inertia_scale =
        r.ranged(p, "inertia_scale", "plant", 1, kMassScaleMin, kMassScaleMax, "");
    s.plant.mismatch.viscous = r.vec<7>(p, "viscous_friction", "plant", Vec7::Zero());
    s.plant.mismatch.coulomb = r.vec<7>(p, "coulomb_friction", "plant", Vec7::Zero());
    r.check_range(s.plant.mismatch.viscous, "plant.viscous_friction", 0, kFrictionMax, "N m s/rad");
    r.check_range(s.plant.mismatch.coulomb, "plant.coulomb_friction", 0, kFrictionMax, "N m");
    s.plant.solver_iterations =
        static_cast<int>(r.integer(p, "solver_iterations", "plant", 50, 1, 100000));
    s.plant.tool_radius = r.positive(p, "tool_radius", "plant", 0.005);
    r.check_range(s.plant.tool_radius, "plant.tool_radius", 0, kToolRadiusMax, "m");
    if (p.contains("sensor")) {
      const json& se = p.at("sensor");
      r.only(se, "plant.sensor",
             {"encoder_counts_per_rev", "q_noise", "qd_noise", "delay_cycles", "one_cycle_delay",
              "force_noise", "force_bias", "glitches", "seed", "comment"});
      const double counts = r.num(se, "encoder_counts_per_rev", "plant.sensor", 0);
      if (counts != 0 &&
          !(counts == std::floor(counts) && counts >= kEncoderMin && counts <= kEncoderMax))
        r.fail("plant.sensor.encoder_counts_per_rev",
               num_text(counts) +
                   ": expected 0 (no quantization) or a whole "
                   "number from " +
                   num_text(kEncoderMin) + " to " + num_text(kEncoderMax));
      s.plant.sensor.encoder_counts_per_rev = counts;
      s.plant.sensor.q_noise = r.ranged(se, "q_noise", "plant.sensor", 0, 0, kQNoiseMax, "rad");
      s.plant.sensor.qd_noise =
          r.ranged(se, "qd_noise", "plant.sensor", 0, 0, kQdNoiseMax, "rad/s");
      s.plant.sensor.force_noise =
          r.ranged(se, "force_noise", "plant.sensor", 0, 0, kForceNoiseMax, "N");
      s.plant.sensor.force_bias = r.vec<3>(se, "force_bias", "plant.sensor", Vec3::Zero());
      r.check_range(s.plant.sensor.force_bias, "plant.sensor.force_bias", -kForceNoiseMax,
                    kForceNoiseMax, "N");
      if (se.contains("glitches")) {
        const json& gs = se.at("glitches");
        if (!gs.is_array()) r.fail("plant.sensor.glitches", "expected an array");
        for (std::size_t i = 0; i < gs.size(); ++i) {
          const std::string w = "plant.sensor.glitches[" + std::to_string(i) + "]";
          r.only(gs[i], w, {"time", "joint", "channel", "size", "comment"});
          SensorGlitch g;
          g.time = r.num(r.req(gs[i], "time", w), w + ".time");
          r.check_range(g.time, w + ".time", 0, s.duration, "s", "the run");
          const double joint = r.num(r.req(gs[i], "joint", w), w + ".joint");
          if (joint != std::floor(joint) || joint < 1 || joint > 7)
            r.fail(w + ".joint", "expected an integer 1..7");
          g.joint = static_cast<int>(joint);
          const std::string ch = r.text(gs[i], "channel", w);
          if (ch != "q" && ch != "qd") r.fail(w + ".channel", "expected \"q\" or \"qd\"");
          g.velocity = ch == "qd";
          g.size = r.num(r.req(gs[i], "size", w), w + ".size");
          if (g.velocity)
            r.check_range(g.size, w + ".size", -kGlitchQdMax, kGlitchQdMax, "rad/s");
          else
            r.check_range(g.size, w + ".size", -kGlitchQMax, kGlitchQMax, "rad");
          s.plant.sensor.glitches.push_back(g);
        }
        std::stable_sort(s.plant.sensor.glitches.begin(), s.plant.sensor.glitches.end(),
                         [](const SensorGlitch& a, const SensorGlitch& b) { return a.time < b.time; });
      }
      // delay_cycles; one_cycle_delay (true = 1 cycle) is the older spelling.
      if (se.contains("delay_cycles") && se.contains("one_cycle_delay"))
        r.fail("plant.sensor.one_cycle_delay", "give either delay_cycles or one_cycle_delay");
      s.plant.sensor.delay_cycles =
          static_cast<int>(r.integer(se, "delay_cycles", "plant.sensor", 0, 0, kMaxSensorDelay));
      if (r.boolean(se, "one_cycle_delay", "plant.sensor", false)) s.plant.sensor.delay_cycles = 1;
      // Seeds up to 2^53: every whole number a JSON double holds exactly.
      s.plant.sensor.seed =
          static_cast<std::uint64_t>(r.integer(se, "seed", "plant.sensor", 1, 0, 1LL << 53));
    }
  }
  if (j.contains("platform")) {
    const json& p = j.at("platform");
    r.only(p, "platform",
           {"enabled", "gap_below_tip", "top_center", "half_extents", "stiffness", "damping",
            "friction", "comment"});
    auto& pl = s.plant.platform;
    pl.enabled = r.boolean(p, "enabled", "platform", true);
    if (p.contains("gap_below_tip") && p.contains("top_center"))
      r.fail("platform.top_center", "give either gap_below_tip or top_center, not both");
    pl.half_extents = r.vec<3>(p, "half_extents", "platform", pl.half_extents);
    if ((pl.half_extents.array() <= 0).any()) r.fail("platform.half_extents", "must be positive");
    r.check_range(pl.half_extents, "platform.half_extents", 0, 2, "m");
    pl.stiffness = r.positive(p, "stiffness", "platform", pl.stiffness);
    pl.damping = r.nonneg(p, "damping", "platform", pl.damping);
    pl.friction = r.nonneg(p, "friction", "platform", pl.friction);
    if (p.contains("gap_below_tip")) {
      s.platform_gap_below_tip = r.num(p.at("gap_below_tip"), "platform.gap_below_tip");
      r.check_range(*s.platform_gap_below_tip, "platform.gap_below_tip", 0, kGapMax, "m",
                    "the platform top below the tool tip at q0; 0: touching");
    } else if (p.contains("top_center")) {
      pl.top_center = r.vec<3>(p.at("top_center"), "platform.top_center", false);
      r.check_range(pl.top_center, "platform.top_center", -3, 3, "m");
    } else if (pl.enabled) {
      r.fail("platform", "an enabled platform needs gap_below_tip or top_center");
    }
    if (pl.enabled && !s.platform_gap_below_tip) {
      // The tool tip must start on or above the platform, not inside it.
      const auto T0 = dh_forward(robot, s.q0);
      const Vec3 tip = T0[7].block<3, 3>(0, 0) * robot.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
      const bool over = std::abs(tip.x() - pl.top_center.x()) <= pl.half_extents.x() &&
                        std::abs(tip.y() - pl.top_center.y()) <= pl.half_extents.y();
      if (over && pl.top_center.z() > tip.z())
        r.fail("platform.top_center",
               "the top (z = " + num_text(pl.top_center.z()) +
                   " m) is above the tool tip at q0 (z = " + num_text(tip.z()) +
                   " m): expected at most the tip's height");
    }
  }

  // Intervals (reporting windows), then the pushes that act in them.
  if (j.contains("intervals")) {
    const json& is = j.at("intervals");
    if (!is.is_array()) r.fail("intervals", "expected an array");
    for (std::size_t i = 0; i < is.size(); ++i) {
      const std::string w = "intervals[" + std::to_string(i) + "]";
      r.only(is[i], w, {"name", "start", "end", "comment"});
      Interval iv;
      iv.name = r.text(is[i], "name", w);
      if (!plain_name(iv.name, 32) || iv.name.find('.') != std::string::npos || iv.name == "all" ||
          iv.name == "pushes" || iv.name == "after")
        r.fail(w + ".name", "\"" + iv.name.substr(0, 40) +
                                "\": expected 1 to 32 letters, digits, '_' or '-', "
                                "not \"all\", \"pushes\" or \"after\" (window names)");
      for (const Interval& x : s.intervals)
        if (x.name == iv.name) r.fail(w + ".name", "\"" + iv.name + "\" is used twice");
      iv.start = r.num(r.req(is[i], "start", w), w + ".start");
      r.check_range(iv.start, w + ".start", 0, s.duration, "s", "the run");
      iv.end = r.num(r.req(is[i], "end", w), w + ".end");
      if (!(iv.end > iv.start)) r.fail(w + ".end", "must be after start");
      r.check_range(iv.end, w + ".end", iv.start, s.duration, "s",
                    "from start to the end of the run");
      s.intervals.push_back(iv);
    }
  }
  const bool derive_intervals = s.intervals.empty();
  if (j.contains("pushes")) {
    const json& ps = j.at("pushes");
    if (!ps.is_array()) r.fail("pushes", "expected an array");
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const std::string w = "pushes[" + std::to_string(i) + "]";
      r.only(ps[i], w, {"interval", "link", "point", "force", "start", "end", "ramp", "comment"});
      Push p;
      p.interval = r.text(ps[i], "interval", w);
      const double link = r.num(r.req(ps[i], "link", w), w + ".link");
      if (link != std::floor(link) || link < 1 || link > 7)
        r.fail(w + ".link", "expected an integer 1..7");
      p.link = static_cast<int>(link);
      p.point = r.vec<3>(ps[i], "point", w, Vec3::Zero());
      r.check_range(p.point, w + ".point", -kPushPointMax, kPushPointMax, "m",
                    "a point of the link, DH frame");
      p.force = r.vec<3>(r.req(ps[i], "force", w), w + ".force");
      if (!(p.force.norm() <= kPushForceMax))
        r.fail(w + ".force", "|force| = " + num_text(p.force.norm()) +
                                 " N is outside the accepted range " +
                                 range_text(0, kPushForceMax, "N"));
      p.t_start = r.num(r.req(ps[i], "start", w), w + ".start");
      r.check_range(p.t_start, w + ".start", 0, s.duration, "s", "the run");
      p.t_end = r.num(r.req(ps[i], "end", w), w + ".end");
      if (!(p.t_end > p.t_start)) r.fail(w + ".end", "must be after start");
      r.check_range(p.t_end, w + ".end", p.t_start, s.duration, "s",
                    "from start to the end of the run");
      p.ramp = r.nonneg(ps[i], "ramp", w, 0.2);
      if (2 * p.ramp > p.t_end - p.t_start)
        r.fail(w + ".ramp", "two ramps do not fit between start and end");
      if (!derive_intervals) {
        const Interval* own = nullptr;
        std::string names;
        for (const Interval& x : s.intervals) {
          if (x.name == p.interval) own = &x;
          names += (names.empty() ? "" : ", ") + x.name;
        }
        if (!own)
          r.fail(w + ".interval",
                 "no interval named \"" + p.interval + "\" (intervals: " + names + ")");
        if (p.t_start < own->start - 1e-9 || p.t_end > own->end + 1e-9)
          r.fail(w + ".start", "the push (" + num_text(p.t_start) + " to " + num_text(p.t_end) +
                                   " s) must lie within its interval " + own->name + " " +
                                   range_text(own->start, own->end, "s"));
      } else if (!plain_name(p.interval, 32) || p.interval.find('.') != std::string::npos ||
                 p.interval == "all" || p.interval == "pushes" || p.interval == "after") {
        r.fail(w + ".interval", "\"" + p.interval.substr(0, 40) +
                                    "\": expected 1 to 32 letters, digits, '_' or '-'");
      }
      s.pushes.push_back(p);
    }
  }
  // Collision pipeline and real impacts (issue 12, docs/collisions.md).
  if (j.contains("sensing")) {  // the controller's stated sensor model (sensing.hpp)
    const json& c = j.at("sensing");
    r.only(c, "sensing",
           {"plausibility", "encoder_counts_per_rev", "q_noise", "qd_noise", "tare_force_at_start",
            "estimator", "estimator_process_scale", "estimator_position", "comment"});
    SensingScenario& m = s.sensing;
    m.plausibility = r.boolean(c, "plausibility", "sensing", m.plausibility);
    m.encoder_counts_per_rev =
        r.ranged(c, "encoder_counts_per_rev", "sensing", m.encoder_counts_per_rev, 0, kEncoderMax, "");
    m.q_noise = r.ranged(c, "q_noise", "sensing", m.q_noise, 0, 0.01, "rad");
    m.qd_noise = r.ranged(c, "qd_noise", "sensing", m.qd_noise, 0, 1, "rad/s");
    m.tare_force_at_start = r.boolean(c, "tare_force_at_start", "sensing", m.tare_force_at_start);
    m.estimator = r.boolean(c, "estimator", "sensing", m.estimator);
    m.estimator_process_scale = r.ranged(c, "estimator_process_scale", "sensing",
                                         m.estimator_process_scale, 0.01, 100, "");
    m.estimator_position = r.boolean(c, "estimator_position", "sensing", m.estimator_position);
  }
  if (j.contains("loop_design")) {  // config.hpp LoopDesign
    const json& c = j.at("loop_design");
    r.only(c, "loop_design", {"shaping", "inertia_margin", "delay_cycles", "comment"});
    s.loop.shaping = r.boolean(c, "shaping", "loop_design", true);
    s.loop.inertia_margin = r.ranged(c, "inertia_margin", "loop_design", s.loop.inertia_margin, 0.1, 1, "");
    s.loop.delay_cycles = static_cast<int>(r.integer(c, "delay_cycles", "loop_design", s.loop.delay_cycles, 0, 3));
  }
  if (j.contains("collision")) {
    const json& c = j.at("collision");
    r.only(c, "collision", {"enabled", "reaction", "noise_levels", "comment"});
    s.collision.enabled = r.boolean(c, "enabled", "collision", true);
    s.collision.noise_levels = r.boolean(c, "noise_levels", "collision", false);
    s.collision.reaction = r.text(c, "reaction", "collision", "reflex");
    if (s.collision.reaction != "continue" && s.collision.reaction != "reflex" &&
        s.collision.reaction != "stop")
      r.fail("collision.reaction", "expected \"continue\", \"reflex\" or \"stop\"");
  }
  if (j.contains("impacts")) {
    const json& is = j.at("impacts");
    if (!is.is_array()) r.fail("impacts", "expected an array");
    for (std::size_t i = 0; i < is.size(); ++i) {
      const std::string w = "impacts[" + std::to_string(i) + "]";
      r.only(is[i], w,
             {"link", "point", "direction", "speed", "mass", "radius", "time", "lead",
              "stiffness", "damping", "push_time", "hold_time", "comment"});
      Impactor im;
      const double link = r.num(r.req(is[i], "link", w), w + ".link");
      if (link != std::floor(link) || link < 1 || link > 7)
        r.fail(w + ".link", "expected an integer 1..7");
      im.link = static_cast<int>(link);
      im.point = r.vec<3>(r.req(is[i], "point", w), w + ".point");
      r.check_range(im.point, w + ".point", -kPushPointMax, kPushPointMax, "m",
                    "a point of the link's surface, DH frame");
      im.direction = r.vec<3>(r.req(is[i], "direction", w), w + ".direction");
      r.check_range(im.direction, w + ".direction", -1e3, 1e3, "", "a direction (normalized)");
      if (!(im.direction.norm() > 1e-6)) r.fail(w + ".direction", "expected a non-zero vector");
      im.speed = r.ranged(is[i], "speed", w, im.speed, 0.01, 5.0, "m/s");
      im.mass = r.ranged(is[i], "mass", w, im.mass, 0.05, 50.0, "kg");
      im.radius = r.ranged(is[i], "radius", w, im.radius, 0.005, 0.5, "m");
      im.time = r.num(r.req(is[i], "time", w), w + ".time");
      r.check_range(im.time, w + ".time", 0, s.duration, "s", "the run");
      im.lead = r.ranged(is[i], "lead", w, im.lead, 0.001, 1.0, "s");
      if (im.lead > im.time) r.fail(w + ".lead", "the path would start before the run");
      im.stiffness = r.ranged(is[i], "stiffness", w, im.stiffness, 100.0, 1e6, "N/m");
      im.damping = r.ranged(is[i], "damping", w, im.damping, 0.0, 1e4, "N s/m");
      im.push_time = r.ranged(is[i], "push_time", w, im.push_time, 0.0, 10.0, "s");
      im.hold_time = r.ranged(is[i], "hold_time", w, im.hold_time, 0.0, 10.0, "s");
      s.plant.impactors.push_back(im);
    }
  }
  // Without "intervals", each push label is an interval from its first push's start to
  // its last push's end.
  if (derive_intervals) {
    for (const Push& p : s.pushes) {
      Interval* own = nullptr;
      for (Interval& x : s.intervals)
        if (x.name == p.interval) own = &x;
      if (!own) {
        s.intervals.push_back({p.interval, p.t_start, p.t_end});
      } else {
        own->start = std::min(own->start, p.t_start);
        own->end = std::max(own->end, p.t_end);
      }
    }
  }
  return s;
}

}  // namespace lwrctl::sim
