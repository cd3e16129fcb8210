#include "lwrctl/sim/scenario.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <regex>
#include <set>
#include <system_error>
#include <type_traits>
#include <variant>

#include "lwrctl/board/config_file.hpp"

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
  void only(const json& j, const std::string& where, const std::vector<std::string>& keys) const {
    if (!j.is_object()) fail(where.empty() ? "(top level)" : where, "expected an object");
    for (const auto& [k, v] : j.items())
      if (std::find(keys.begin(), keys.end(), k) == keys.end())
        fail(join(where, k), "unknown field (typo?)");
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

// ---------------------------------------------------------------------------
// The scenario keys as tables. Each row names a key of a section, the field of the
// section's struct it is read into (the field's initial value is the default), and its
// check; read_keys() reads every row with the Reader, so the messages are the Reader's.
// Keys with rules across fields (either-or keys, ranges that depend on dt, enumerations)
// are read by code after their section's table.
enum class Check {
  kRange,         // a number in [lo, hi]
  kPositive,      // a number > 0, then at most hi
  kNonneg,        // a number >= 0
  kWhole,         // a whole number in [lo, hi]
  kFlag,          // true or false
  kVector,        // 3 or 7 numbers (one broadcasts), each in [lo, hi]
  kVectorNonneg,  // 3 or 7 numbers, none negative
};

template <class T>
struct Key {
  const char* name;
  std::variant<double T::*, int T::*, std::uint64_t T::*, bool T::*, Vec3 T::*, Vec7 T::*> field;
  Check check = Check::kRange;
  double lo = 0;
  double hi = std::numeric_limits<double>::infinity();
  const char* unit = "";
};

template <class T, std::size_t N>
void read_keys(const Reader& r, const json& j, const std::string& where,
               const std::array<Key<T>, N>& keys, T& out) {
  for (const Key<T>& k : keys) {
    const std::string field = Reader::join(where, k.name);
    std::visit(
        [&](auto member) {
          auto& v = out.*member;
          using V = std::remove_reference_t<decltype(v)>;
          if constexpr (std::is_same_v<V, bool>) {
            v = r.boolean(j, k.name, where, v);
          } else if constexpr (std::is_same_v<V, int> || std::is_same_v<V, std::uint64_t>) {
            v = static_cast<V>(r.integer(j, k.name, where, static_cast<long long>(v),
                                         static_cast<long long>(k.lo),
                                         static_cast<long long>(k.hi)));
          } else if constexpr (std::is_same_v<V, double>) {
            if (k.check == Check::kPositive) {
              v = r.positive(j, k.name, where, v);
              if (std::isfinite(k.hi)) r.check_range(v, field, 0, k.hi, k.unit);
            } else if (k.check == Check::kNonneg) {
              v = r.nonneg(j, k.name, where, v);
            } else {
              v = r.ranged(j, k.name, where, v, k.lo, k.hi, k.unit);
            }
          } else {
            v = r.vec<V::RowsAtCompileTime>(j, k.name, where, v);
            if (k.check == Check::kVectorNonneg) {
              if ((v.array() < 0).any()) r.fail(field, "must not be negative");
            } else if (std::isfinite(k.hi)) {
              r.check_range(v, field, k.lo, k.hi, k.unit);
            }
          }
        },
        k.field);
  }
}

// The names of a table's keys and of the keys its section reads by code, for Reader::only.
template <class... Tables>
std::vector<std::string> key_names(std::initializer_list<const char*> by_code,
                                   const Tables&... tables) {
  std::vector<std::string> names(by_code.begin(), by_code.end());
  names.emplace_back("comment");
  (
      [&] {
        for (const auto& k : tables) names.emplace_back(k.name);
      }(),
      ...);
  return names;
}

// JSON with every object's keys unique (board::parse_unique_keys(), the board's files'
// rule too), a key given twice a ScenarioError naming the field.
json parse_unique_keys(std::istream& in, const std::filesystem::path& file) {
  return board::parse_unique_keys(in, [&](const std::string& field) {
    throw ScenarioError(file.string() + ": field '" + field +
                        "': given twice (a JSON key must be unique)");
  });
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
constexpr double kQNoiseMax = 0.05, kQdNoiseMax = 1, kForceNoiseMax = 50;
constexpr double kGapMax = 0.2;                            // m
constexpr double kPushForceMax = 1000;                     // |F| [N]
constexpr double kPushPointMax = 1;                        // per axis [m]
constexpr double kTauExtLimitMax = 1000;                   // fallback [N m]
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

namespace {

// The key tables of the sections (the fields' initial values are the defaults).
const std::array<Key<Scenario>, 2> kNullSpaceKeys{{
    {"stiffness", &Scenario::null_stiffness, Check::kVectorNonneg},
    {"damping", &Scenario::null_damping, Check::kVectorNonneg},
}};
const std::array<Key<Scenario>, 4> kFallbackKeys{{
    {"enabled", &Scenario::fallback_enabled, Check::kFlag},
    {"tau_ext_limit", &Scenario::fallback_limit, Check::kPositive, 0, kTauExtLimitMax, "N m"},
    {"stiffness", &Scenario::fallback_stiffness, Check::kVector, 0,
     firmware::limits::kMaxJointStiffness, "N m/rad"},
    {"damping", &Scenario::fallback_damping, Check::kVector, 0, firmware::limits::kMaxJointDamping,
     "N m s/rad"},
}};
const std::array<Key<MismatchOptions>, 5> kMismatchKeys{{
    {"mass_scale", &MismatchOptions::mass_scale, Check::kRange, kMassScaleMin, kMassScaleMax},
    {"link_mass_scale", &MismatchOptions::link_mass_scale, Check::kVector, kMassScaleMin,
     kMassScaleMax},
    {"inertia_scale", &MismatchOptions::inertia_scale, Check::kRange, kMassScaleMin, kMassScaleMax},
    {"viscous_friction", &MismatchOptions::viscous, Check::kVector, 0, kFrictionMax, "N m s/rad"},
    {"coulomb_friction", &MismatchOptions::coulomb, Check::kVector, 0, kFrictionMax, "N m"},
}};
const std::array<Key<PlantOptions>, 2> kPlantKeys{{
    {"solver_iterations", &PlantOptions::solver_iterations, Check::kWhole, 1, 100000},
    {"tool_radius", &PlantOptions::tool_radius, Check::kPositive, 0, kToolRadiusMax, "m"},
}};
const std::array<Key<SensorOptions>, 5> kSensorKeys{{
    {"q_noise", &SensorOptions::q_noise, Check::kRange, 0, kQNoiseMax, "rad"},
    {"qd_noise", &SensorOptions::qd_noise, Check::kRange, 0, kQdNoiseMax, "rad/s"},
    {"force_noise", &SensorOptions::force_noise, Check::kRange, 0, kForceNoiseMax, "N"},
    {"force_bias", &SensorOptions::force_bias, Check::kVector, -kForceNoiseMax, kForceNoiseMax,
     "N"},
    // Seeds up to 2^53: every whole number a JSON double holds exactly.
    {"seed", &SensorOptions::seed, Check::kWhole, 0, static_cast<double>(1LL << 53)},
}};
const std::array<Key<PlatformOptions>, 3> kPlatformKeys{{
    {"stiffness", &PlatformOptions::stiffness, Check::kPositive},
    {"damping", &PlatformOptions::damping, Check::kNonneg},
    {"friction", &PlatformOptions::friction, Check::kNonneg},
}};
const std::array<Key<SensingScenario>, 8> kSensingKeys{{
    {"plausibility", &SensingScenario::plausibility, Check::kFlag},
    {"encoder_counts_per_rev", &SensingScenario::encoder_counts_per_rev, Check::kRange, 0,
     kEncoderCountsMax},
    {"q_noise", &SensingScenario::q_noise, Check::kRange, 0, 0.01, "rad"},
    {"qd_noise", &SensingScenario::qd_noise, Check::kRange, 0, 1, "rad/s"},
    {"tare_force_at_start", &SensingScenario::tare_force_at_start, Check::kFlag},
    {"estimator", &SensingScenario::estimator, Check::kFlag},
    {"estimator_process_scale", &SensingScenario::estimator_process_scale, Check::kRange, 0.01,
     100},
    {"estimator_position", &SensingScenario::estimator_position, Check::kFlag},
}};
const std::array<Key<LoopScenario>, 3> kLoopKeys{{
    {"shaping", &LoopScenario::shaping, Check::kFlag},
    {"inertia_margin", &LoopScenario::inertia_margin, Check::kRange, 0.1, 1},
    {"delay_cycles", &LoopScenario::delay_cycles, Check::kWhole, 0, 3},
}};
const std::array<Key<CollisionScenario>, 10> kCollisionKeys{{
    {"enabled", &CollisionScenario::enabled, Check::kFlag},
    {"velocity_window", &CollisionScenario::velocity_window, Check::kWhole, 0,
     firmware::kMaxVelocityWindow},
    {"velocity_window_delay", &CollisionScenario::velocity_window_delay, Check::kWhole, 0,
     firmware::kMaxVelocityWindowDelay},
    {"velocity_window_baseline", &CollisionScenario::velocity_window_baseline, Check::kWhole, 0,
     firmware::kMaxVelocityWindowBaseline},
    {"noise_levels", &CollisionScenario::noise_levels, Check::kFlag},
    {"derived_levels", &CollisionScenario::derived_levels, Check::kFlag},
    {"derived_window_levels", &CollisionScenario::derived_window_levels, Check::kFlag},
    {"noise_at_pose", &CollisionScenario::noise_at_pose, Check::kFlag},
    {"hold_stiffness", &CollisionScenario::hold_stiffness, Check::kVector, 0,
     firmware::limits::kMaxJointStiffness, "N m/rad"},
    {"hold_damping", &CollisionScenario::hold_damping, Check::kVector, 0,
     firmware::limits::kMaxJointDamping, "N m s/rad"},
}};
const std::array<Key<Impactor>, 8> kImpactKeys{{
    {"speed", &Impactor::speed, Check::kRange, 0.01, 5.0, "m/s"},
    {"mass", &Impactor::mass, Check::kRange, 0.05, 50.0, "kg"},
    {"radius", &Impactor::radius, Check::kRange, 0.005, 0.5, "m"},
    {"lead", &Impactor::lead, Check::kRange, 0.001, 1.0, "s"},
    {"stiffness", &Impactor::stiffness, Check::kRange, 100.0, 1e6, "N/m"},
    {"damping", &Impactor::damping, Check::kRange, 0.0, 1e4, "N s/m"},
    {"push_time", &Impactor::push_time, Check::kRange, 0.0, 10.0, "s"},
    {"hold_time", &Impactor::hold_time, Check::kRange, 0.0, 10.0, "s"},
}};

// A link number 1..7.
int read_link(const Reader& r, const json& j, const std::string& w) {
  const double link = r.num(r.req(j, "link", w), w + ".link");
  if (link != std::floor(link) || link < 1 || link > 7)
    r.fail(w + ".link", "expected an integer 1..7");
  return static_cast<int>(link);
}

// A time within the run, required.
double read_time(const Reader& r, const json& j, const char* key, const std::string& w, double lo,
                 double hi, const char* note) {
  const double t = r.num(r.req(j, key, w), w + "." + key);
  r.check_range(t, w + "." + key, lo, hi, "s", note);
  return t;
}

// The parts of one scenario file, read section by section in the order of
// scenario_from_json; each method reads one section into `s`.
class ScenarioParts {
 public:
  ScenarioParts(const Reader& r, Scenario& s) : r_(r), s_(s) {}

  void top(const json& j, const std::filesystem::path& file) {
    s_.file = file;
    s_.name = r_.text(j, "name", "", file.stem().string());
    if (!plain_name(s_.name, 64))
      r_.fail("name", std::string(j.contains("name") ? "" : "(default: the file name) ") + "\"" +
                          s_.name.substr(0, 80) +
                          "\": expected 1 to 64 letters, digits, '_', '-' or '.', starting with "
                          "a letter or digit (it names the output folder)");
    s_.description = r_.text(j, "description", "", std::string());
    stack_ = r_.text(j, "stack", "");
    if (stack_ == "CaseI")
      s_.stack = StackKind::kCaseI;
    else if (stack_ == "CaseII")
      s_.stack = StackKind::kCaseII;
    else if (stack_ == "CaseIII")
      s_.stack = StackKind::kCaseIII;
    else
      r_.fail("stack", "expected \"CaseI\", \"CaseII\" or \"CaseIII\", got \"" + stack_ + "\"");
    s_.dt = r_.positive(j, "dt", "", 1e-3);
    r_.check_range(s_.dt, "dt", kDtMin, kDtMax, "s");
    s_.plant.dt = s_.dt;
    s_.duration = r_.positive(j, "duration", "", 10);
    if (s_.duration < s_.dt)
      r_.fail("duration", "shorter than one step dt = " + num_text(s_.dt) + " s");
    s_.csv_every = static_cast<int>(r_.integer(j, "csv_every", "", 2, 1, 1000000));
  }

  // The robot: its joint limits bound q0, qd0 and q_d; the platform is placed from its
  // kinematics.
  void robot_and_start(const json& j) {
    std::error_code ec;
    s_.robot_file =
        j.contains("robot") ? source_dir() / r_.text(j, "robot", "") : default_description_path();
    if (!std::filesystem::is_regular_file(s_.robot_file, ec))
      r_.fail("robot", "no such robot parameter file: " + s_.robot_file.string());
    try {
      robot_ = load_description(s_.robot_file);
    } catch (const std::exception& e) {
      r_.fail("robot", std::string("cannot use the robot parameter file: ") + e.what());
    }
    s_.q0 = r_.vec<7>(r_.req(j, "q0", ""), "q0", false);
    check_joints(s_.q0, "q0");
    s_.qd0 = r_.vec<7>(j, "qd0", "", Vec7::Zero());
    for (int i = 0; i < 7; ++i)
      r_.check_range(s_.qd0[i], "qd0[" + std::to_string(i) + "]", -robot_.qd_max[i],
                     robot_.qd_max[i], "rad/s",
                     "joint " + std::to_string(i + 1) + " velocity limit");
  }

  // Tasks, in the stack's flat order (firmware/include/lwrctl/firmware/task_stack.hpp).
  void tasks(const json& j) {
    const json& tasks = r_.req(j, "tasks", "");
    const auto expected = expected_tasks(s_.stack);
    if (!tasks.is_array() || tasks.size() != expected.size())
      r_.fail("tasks",
              "expected an array of " + std::to_string(expected.size()) + " tasks for " + stack_);
    for (std::size_t i = 0; i < expected.size(); ++i)
      s_.tasks.push_back(task(tasks[i], "tasks[" + std::to_string(i) + "]", expected[i]));
  }

  void null_space(const json& n) {
    r_.only(n, "null_space", key_names({"q_d"}, kNullSpaceKeys));
    if (n.contains("q_d")) {
      s_.null_q_d = r_.vec<7>(n.at("q_d"), "null_space.q_d", false);
      check_joints(*s_.null_q_d, "null_space.q_d");
    }
    read_keys(r_, n, "null_space", kNullSpaceKeys, s_);
  }

  void observer(const json& o) {
    r_.only(o, "observer", {"gain", "discretization", "comment"});
    s_.discretization = r_.text(o, "discretization", "observer", s_.discretization);
    if (s_.discretization != "trapezoid" && s_.discretization != "euler")
      r_.fail("observer.discretization", "expected \"trapezoid\" or \"euler\"");
    s_.observer_gain = r_.positive(o, "gain", "observer", s_.observer_gain);
    // The discrete observer pole in [0, 1): K dt <= 1 (Euler: 1 - K dt), <= 2 (trapezoid).
    const bool euler = s_.discretization == "euler";
    r_.check_range(
        s_.observer_gain, "observer.gain", 0, (euler ? 1 : 2) / s_.dt, "1/s",
        euler ? "K dt <= 1 for the Euler observer" : "K dt <= 2 for the trapezoidal observer");
  }

  void fallback(const json& f) {
    r_.only(f, "fallback", key_names({}, kFallbackKeys));
    read_keys(r_, f, "fallback", kFallbackKeys, s_);
  }

  void plant(const json& p) {
    r_.only(p, "plant", key_names({"sensor"}, kMismatchKeys, kPlantKeys));
    MismatchOptions& m = s_.plant.mismatch;
    read_keys(r_, p, "plant", kMismatchKeys, m);
    for (int k = 0; k < 7; ++k)
      if (m.link_mass_scale[k] * m.mass_scale < kMassScaleMin ||
          m.link_mass_scale[k] * m.mass_scale > kMassScaleMax)
        r_.fail("plant.link_mass_scale", "times mass_scale must stay in [" +
                                             num_text(kMassScaleMin) + ", " +
                                             num_text(kMassScaleMax) + "]");
    read_keys(r_, p, "plant", kPlantKeys, s_.plant);
    if (p.contains("sensor")) sensor(p.at("sensor"));
  }

  void platform(const json& p) {
    r_.only(p, "platform",
            key_names({"enabled", "gap_below_tip", "top_center", "half_extents"}, kPlatformKeys));
    auto& pl = s_.plant.platform;
    pl.enabled = r_.boolean(p, "enabled", "platform", true);  // a platform section: on
    if (p.contains("gap_below_tip") && p.contains("top_center"))
      r_.fail("platform.top_center", "give either gap_below_tip or top_center, not both");
    pl.half_extents = r_.vec<3>(p, "half_extents", "platform", pl.half_extents);
    if ((pl.half_extents.array() <= 0).any()) r_.fail("platform.half_extents", "must be positive");
    r_.check_range(pl.half_extents, "platform.half_extents", 0, 2, "m");
    read_keys(r_, p, "platform", kPlatformKeys, pl);
    if (p.contains("gap_below_tip")) {
      s_.platform_gap_below_tip = r_.num(p.at("gap_below_tip"), "platform.gap_below_tip");
      r_.check_range(*s_.platform_gap_below_tip, "platform.gap_below_tip", 0, kGapMax, "m",
                     "the platform top below the tool tip at q0; 0: touching");
    } else if (p.contains("top_center")) {
      pl.top_center = r_.vec<3>(p.at("top_center"), "platform.top_center", false);
      r_.check_range(pl.top_center, "platform.top_center", -3, 3, "m");
    } else if (pl.enabled) {
      r_.fail("platform", "an enabled platform needs gap_below_tip or top_center");
    }
    if (pl.enabled && !s_.platform_gap_below_tip) {
      // The tool tip must start on or above the platform, not inside it.
      const auto T0 = dh_forward(robot_, s_.q0);
      const Vec3 tip =
          T0[7].block<3, 3>(0, 0) * robot_.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
      const bool over = std::abs(tip.x() - pl.top_center.x()) <= pl.half_extents.x() &&
                        std::abs(tip.y() - pl.top_center.y()) <= pl.half_extents.y();
      if (over && pl.top_center.z() > tip.z())
        r_.fail("platform.top_center",
                "the top (z = " + num_text(pl.top_center.z()) +
                    " m) is above the tool tip at q0 (z = " + num_text(tip.z()) +
                    " m): expected at most the tip's height");
    }
  }

  // Intervals (reporting windows); the pushes that act in them come after.
  void intervals(const json& is) {
    if (!is.is_array()) r_.fail("intervals", "expected an array");
    for (std::size_t i = 0; i < is.size(); ++i) {
      const std::string w = "intervals[" + std::to_string(i) + "]";
      r_.only(is[i], w, {"name", "start", "end", "comment"});
      Interval iv;
      iv.name = r_.text(is[i], "name", w);
      if (!window_name(iv.name))
        r_.fail(w + ".name", "\"" + iv.name.substr(0, 40) +
                                 "\": expected 1 to 32 letters, digits, '_' or '-', "
                                 "not \"all\", \"pushes\" or \"after\" (window names)");
      for (const Interval& x : s_.intervals)
        if (x.name == iv.name) r_.fail(w + ".name", "\"" + iv.name + "\" is used twice");
      iv.start = read_time(r_, is[i], "start", w, 0, s_.duration, "the run");
      iv.end = r_.num(r_.req(is[i], "end", w), w + ".end");
      if (!(iv.end > iv.start)) r_.fail(w + ".end", "must be after start");
      r_.check_range(iv.end, w + ".end", iv.start, s_.duration, "s",
                     "from start to the end of the run");
      s_.intervals.push_back(iv);
    }
  }

  void pushes(const json& ps, bool derive_intervals) {
    if (!ps.is_array()) r_.fail("pushes", "expected an array");
    for (std::size_t i = 0; i < ps.size(); ++i)
      s_.pushes.push_back(push(ps[i], "pushes[" + std::to_string(i) + "]", derive_intervals));
  }

  void sensing(const json& c) {  // the controller's stated sensor model (sensing.hpp)
    r_.only(c, "sensing", key_names({}, kSensingKeys));
    read_keys(r_, c, "sensing", kSensingKeys, s_.sensing);
  }

  void loop_design(const json& c) {  // config.hpp LoopDesign
    r_.only(c, "loop_design", key_names({}, kLoopKeys));
    read_keys(r_, c, "loop_design", kLoopKeys, s_.loop);
  }

  // Collision pipeline and real impacts (issue 12, docs/collisions.md).
  void collision(const json& c) {
    r_.only(c, "collision", key_names({"reaction"}, kCollisionKeys));
    s_.collision.enabled = true;  // a collision section: on unless it says otherwise
    read_keys(r_, c, "collision", kCollisionKeys, s_.collision);
    s_.collision.reaction = r_.text(c, "reaction", "collision", "reflex");
    if (s_.collision.reaction != "continue" && s_.collision.reaction != "reflex" &&
        s_.collision.reaction != "stop")
      r_.fail("collision.reaction", "expected \"continue\", \"reflex\" or \"stop\"");
  }

  void impacts(const json& is) {
    if (!is.is_array()) r_.fail("impacts", "expected an array");
    for (std::size_t i = 0; i < is.size(); ++i) {
      const std::string w = "impacts[" + std::to_string(i) + "]";
      r_.only(is[i], w, key_names({"link", "point", "direction", "time"}, kImpactKeys));
      Impactor im;
      im.link = read_link(r_, is[i], w);
      im.point = r_.vec<3>(r_.req(is[i], "point", w), w + ".point");
      r_.check_range(im.point, w + ".point", -kPushPointMax, kPushPointMax, "m",
                     "a point of the link's surface, DH frame");
      im.direction = r_.vec<3>(r_.req(is[i], "direction", w), w + ".direction");
      r_.check_range(im.direction, w + ".direction", -1e3, 1e3, "", "a direction (normalized)");
      if (!(im.direction.norm() > 1e-6)) r_.fail(w + ".direction", "expected a non-zero vector");
      im.time = read_time(r_, is[i], "time", w, 0, s_.duration, "the run");
      read_keys(r_, is[i], w, kImpactKeys, im);
      if (im.lead > im.time) r_.fail(w + ".lead", "the path would start before the run");
      s_.plant.impactors.push_back(im);
    }
  }

  // Without "intervals", each push label is an interval from its first push's start to
  // its last push's end.
  void derive_intervals() {
    for (const Push& p : s_.pushes) {
      Interval* own = nullptr;
      for (Interval& x : s_.intervals)
        if (x.name == p.interval) own = &x;
      if (!own) {
        s_.intervals.push_back({p.interval, p.t_start, p.t_end});
      } else {
        own->start = std::min(own->start, p.t_start);
        own->end = std::max(own->end, p.t_end);
      }
    }
  }

 private:
  void check_joints(const Vec7& q, const std::string& field) const {
    for (int i = 0; i < 7; ++i)
      r_.check_range(
          q[i], field + "[" + std::to_string(i) + "]", robot_.q_min[i], robot_.q_max[i], "rad",
          "joint " + std::to_string(i + 1) + " limits of " + s_.robot_file.filename().string());
  }

  static bool window_name(const std::string& n) {
    return plain_name(n, 32) && n.find('.') == std::string::npos && n != "all" && n != "pushes" &&
           n != "after";
  }

  TaskScenario task(const json& t, const std::string& w, const ExpectedTask& expected) const {
    r_.only(t, w,
            {"kind", "point", "label", "x_d", "kp", "kd", "f_d", "kf_p", "kf_i", "kf_d",
             "integral_limit", "comment"});
    TaskScenario ts;
    ts.kind = r_.text(t, "kind", w);
    ts.point = r_.text(t, "point", w, std::string(expected.point));
    if (ts.kind != expected.kind)
      r_.fail(w + ".kind", std::string("expected \"") + expected.kind + "\" for " + stack_ +
                               ", got \"" + ts.kind + "\"");
    if (ts.point != expected.point)
      r_.fail(w + ".point", std::string("expected \"") + expected.point + "\" for " + stack_);
    ts.label = r_.text(t, "label", w, ts.kind + " " + ts.point);
    // Fields of another kind of task would be silently ignored: refuse them.
    const bool force = ts.kind == "force";
    for (const char* k : {"f_d", "kf_p", "kf_i", "kf_d", "integral_limit"})
      if (!force && t.contains(k))
        r_.fail(w + "." + k,
                "only force tasks take " + std::string(k) + " (task kind: " + ts.kind + ")");
    for (const char* k : {"kp", "kd", "x_d"})
      if (force && t.contains(k))
        r_.fail(w + "." + k,
                "a force task takes f_d, kf_p, kf_i, kf_d, integral_limit, not " + std::string(k));
    if (force) {
      ts.f_d = r_.num(r_.req(t, "f_d", w), w + ".f_d");
      r_.check_range(ts.f_d, w + ".f_d", -kForceMax, kForceMax, "N");
      ts.kf_p = r_.nonneg(t, "kf_p", w, 0.08);
      ts.kf_i = r_.nonneg(t, "kf_i", w, 0.5);
      ts.kf_d = r_.nonneg(t, "kf_d", w, 40);
      ts.integral_limit = r_.nonneg(t, "integral_limit", w, 20);
      return ts;
    }
    ts.kp = r_.vec<3>(t, "kp", w, Vec3::Constant(ts.kind == "orientation" ? 400 : 625));
    ts.kd = r_.vec<3>(t, "kd", w, Vec3::Constant(ts.kind == "orientation" ? 40 : 50));
    if ((ts.kp.array() < 0).any()) r_.fail(w + ".kp", "must not be negative");
    if ((ts.kd.array() < 0).any()) r_.fail(w + ".kd", "must not be negative");
    if (t.contains("x_d")) {
      if (ts.kind != "position") r_.fail(w + ".x_d", "only position tasks take x_d");
      if (t.at("x_d").is_string() && t.at("x_d").get<std::string>() == "hold") {
        ts.hold = true;
      } else {
        ts.hold = false;
        ts.x_d = r_.vec<3>(t.at("x_d"), w + ".x_d");
        if (!(ts.x_d.norm() <= kTargetMax))
          r_.fail(w + ".x_d", "|x_d| = " + num_text(ts.x_d.norm()) +
                                  " m is outside the accepted range " +
                                  range_text(0, kTargetMax, "m") +
                                  " (a sphere about the base beyond the reach)");
      }
    }
    return ts;
  }

  void sensor(const json& se) {
    r_.only(se, "plant.sensor",
            key_names({"encoder_counts_per_rev", "delay_cycles", "one_cycle_delay", "glitches"},
                      kSensorKeys));
    SensorOptions& o = s_.plant.sensor;
    const double counts = r_.num(se, "encoder_counts_per_rev", "plant.sensor", 0);
    if (counts != 0 && !(counts == std::floor(counts) && counts >= kEncoderCountsMin &&
                         counts <= kEncoderCountsMax))
      r_.fail("plant.sensor.encoder_counts_per_rev",
              num_text(counts) + ": expected 0 (no quantization) or a whole number from " +
                  num_text(kEncoderCountsMin) + " to " + num_text(kEncoderCountsMax));
    o.encoder_counts_per_rev = counts;
    read_keys(r_, se, "plant.sensor", kSensorKeys, o);
    if (se.contains("glitches")) glitches(se.at("glitches"));
    // delay_cycles; one_cycle_delay (true = 1 cycle) is the older spelling.
    if (se.contains("delay_cycles") && se.contains("one_cycle_delay"))
      r_.fail("plant.sensor.one_cycle_delay", "give either delay_cycles or one_cycle_delay");
    o.delay_cycles =
        static_cast<int>(r_.integer(se, "delay_cycles", "plant.sensor", 0, 0, kMaxSensorDelay));
    if (r_.boolean(se, "one_cycle_delay", "plant.sensor", false)) o.delay_cycles = 1;
  }

  void glitches(const json& gs) {
    if (!gs.is_array()) r_.fail("plant.sensor.glitches", "expected an array");
    auto& out = s_.plant.sensor.glitches;
    for (std::size_t i = 0; i < gs.size(); ++i) {
      const std::string w = "plant.sensor.glitches[" + std::to_string(i) + "]";
      r_.only(gs[i], w, {"time", "joint", "channel", "size", "comment"});
      SensorGlitch g;
      g.time = read_time(r_, gs[i], "time", w, 0, s_.duration, "the run");
      const double joint = r_.num(r_.req(gs[i], "joint", w), w + ".joint");
      if (joint != std::floor(joint) || joint < 1 || joint > 7)
        r_.fail(w + ".joint", "expected an integer 1..7");
      g.joint = static_cast<int>(joint);
      const std::string ch = r_.text(gs[i], "channel", w);
      if (ch != "q" && ch != "qd") r_.fail(w + ".channel", "expected \"q\" or \"qd\"");
      g.velocity = ch == "qd";
      g.size = r_.num(r_.req(gs[i], "size", w), w + ".size");
      if (g.velocity)
        r_.check_range(g.size, w + ".size", -kGlitchQdMax, kGlitchQdMax, "rad/s");
      else
        r_.check_range(g.size, w + ".size", -kGlitchQMax, kGlitchQMax, "rad");
      out.push_back(g);
    }
    std::stable_sort(out.begin(), out.end(),
                     [](const SensorGlitch& a, const SensorGlitch& b) { return a.time < b.time; });
  }

  Push push(const json& pj, const std::string& w, bool derive_intervals) const {
    r_.only(pj, w, {"interval", "link", "point", "force", "start", "end", "ramp", "comment"});
    Push p;
    p.interval = r_.text(pj, "interval", w);
    p.link = read_link(r_, pj, w);
    p.point = r_.vec<3>(pj, "point", w, Vec3::Zero());
    r_.check_range(p.point, w + ".point", -kPushPointMax, kPushPointMax, "m",
                   "a point of the link, DH frame");
    p.force = r_.vec<3>(r_.req(pj, "force", w), w + ".force");
    if (!(p.force.norm() <= kPushForceMax))
      r_.fail(w + ".force", "|force| = " + num_text(p.force.norm()) +
                                " N is outside the accepted range " +
                                range_text(0, kPushForceMax, "N"));
    p.t_start = read_time(r_, pj, "start", w, 0, s_.duration, "the run");
    p.t_end = r_.num(r_.req(pj, "end", w), w + ".end");
    if (!(p.t_end > p.t_start)) r_.fail(w + ".end", "must be after start");
    r_.check_range(p.t_end, w + ".end", p.t_start, s_.duration, "s",
                   "from start to the end of the run");
    p.ramp = r_.nonneg(pj, "ramp", w, 0.2);
    if (2 * p.ramp > p.t_end - p.t_start)
      r_.fail(w + ".ramp", "two ramps do not fit between start and end");
    if (derive_intervals) {
      if (!window_name(p.interval))
        r_.fail(w + ".interval", "\"" + p.interval.substr(0, 40) +
                                     "\": expected 1 to 32 letters, digits, '_' or '-'");
      return p;
    }
    const Interval* own = nullptr;
    std::string names;
    for (const Interval& x : s_.intervals) {
      if (x.name == p.interval) own = &x;
      names += (names.empty() ? "" : ", ") + x.name;
    }
    if (!own)
      r_.fail(w + ".interval",
              "no interval named \"" + p.interval + "\" (intervals: " + names + ")");
    if (p.t_start < own->start - 1e-9 || p.t_end > own->end + 1e-9)
      r_.fail(w + ".start", "the push (" + num_text(p.t_start) + " to " + num_text(p.t_end) +
                                " s) must lie within its interval " + own->name + " " +
                                range_text(own->start, own->end, "s"));
    return p;
  }

  const Reader& r_;
  Scenario& s_;
  std::string stack_;
  RobotDescription robot_;
};

}  // namespace

Scenario scenario_from_json(const json& j, const std::filesystem::path& file) {
  const Reader r(file);
  r.only(j, "", {"name",     "description", "stack",       "duration", "dt",        "q0",
                 "qd0",      "tasks",       "null_space",  "observer", "fallback",  "plant",
                 "platform", "pushes",      "intervals",   "robot",    "csv_every", "collision",
                 "impacts",  "sensing",     "loop_design", "comment"});
  Scenario s;
  ScenarioParts parts(r, s);
  parts.top(j, file);
  parts.robot_and_start(j);
  parts.tasks(j);
  if (j.contains("null_space")) parts.null_space(j.at("null_space"));
  if (j.contains("observer")) parts.observer(j.at("observer"));
  if (j.contains("fallback")) parts.fallback(j.at("fallback"));
  if (j.contains("plant")) parts.plant(j.at("plant"));
  if (j.contains("platform")) parts.platform(j.at("platform"));
  if (j.contains("intervals")) parts.intervals(j.at("intervals"));
  const bool derive_intervals = s.intervals.empty();
  if (j.contains("pushes")) parts.pushes(j.at("pushes"), derive_intervals);
  if (j.contains("sensing")) parts.sensing(j.at("sensing"));
  if (j.contains("loop_design")) parts.loop_design(j.at("loop_design"));
  if (j.contains("collision")) parts.collision(j.at("collision"));
  if (j.contains("impacts")) parts.impacts(j.at("impacts"));
  if (derive_intervals) parts.derive_intervals();
  return s;
}

}  // namespace lwrctl::sim
