// Seeded random scenarios over the schema, valid and invalid mixed, run through the
// lwrctl-sim executable: it never crashes, every exit code is a documented one (and
// not 1, "internal error", nor 4, since the output folders are writable), it never
// exits 0 on a non-finite or incomplete result, and what it reports matches what it
// wrote. Then the library on Scenarios built in code past the file validation
// (absurd values): a non-finite result is always reported as such. Bounded: a fixed
// number of short runs (a few seconds in Release).
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "cli_support.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;
using test::all_finite;
using test::read_file;
using test::run_cli;
using test::test_dir;
using test::write_file;

constexpr std::uint64_t kSeed = 20190707;
constexpr int kCliRuns = 300;
constexpr int kLibraryRuns = 60;

class Gen {
 public:
  explicit Gen(std::uint64_t seed) : rng_(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng_); }
  int index(int n) { return std::uniform_int_distribution<int>(0, n - 1)(rng_); }
  bool chance(double p) { return uniform(0, 1) < p; }
  template <class T>
  T pick(const std::vector<T>& v) {
    return v[static_cast<std::size_t>(index(static_cast<int>(v.size())))];
  }

  // Anything a JSON field could hold: sensible numbers, edge values, absurd values,
  // other types.
  json value() {
    switch (index(12)) {
      case 0:
        return uniform(0, 2);
      case 1:
        return uniform(-2, 2);
      case 2:
        return pick<double>({0.0, 1.0, -1.0, 0.5, 1e-3, 2.0, 10.0, 100.0});
      case 3:
        return pick<double>({1e308, -1e308, 1e-320, -1e-320, 1e300, 1e30, 4e9, -0.0});
      case 4:
        return pick<std::string>({"pi/6", "-pi/2", "pi", "abc", "nan", "inf", "", "hold", "1e999"});
      case 5:
        return json::array();
      case 6:
        return json::object();
      case 7:
        return pick<bool>({true, false});
      case 8:
        return nullptr;
      case 9:
        return json::array({uniform(-1, 1), uniform(-1, 1), uniform(-1, 1)});
      case 10: {
        json a = json::array();
        for (int i = 0; i < 7; ++i) a.push_back(uniform(-1, 1));
        return a;
      }
      default:
        return std::pow(10.0, uniform(-12, 12)) * (chance(0.5) ? 1 : -1);
    }
  }

 private:
  std::mt19937_64 rng_;
};

json base_scenario(Gen& g) {
  json s;
  const int stack = g.index(3);
  s["name"] = "fuzz";
  s["stack"] =
      std::vector<std::string>{"CaseI", "CaseII", "CaseIII"}[static_cast<std::size_t>(stack)];
  s["duration"] = g.uniform(0.02, 0.25);
  s["dt"] = g.pick<double>({0.001, 0.002, 0.0005});
  s["q0"] = json::array({0, "pi/6", 0, "-pi/2", stack == 1 ? json("pi/6") : json(0),
                         stack == 1 ? "-pi/3" : "pi/3", 0});
  if (stack == 0) {
    s["tasks"] = json::array({{{"kind", "force"}, {"point", "tool_tip"}, {"f_d", -5}},
                              {{"kind", "position"}, {"point", "tool_tip"}, {"x_d", "hold"}},
                              {{"kind", "position"}, {"point", "wrist"}}});
    s["platform"] = {{"enabled", true}, {"gap_below_tip", 0.002}};
  } else if (stack == 1) {
    s["tasks"] =
        json::array({{{"kind", "orientation"}, {"point", "tool_tip"}, {"kp", 2500}, {"kd", 100}},
                     {{"kind", "position"}, {"point", "wrist"}},
                     {{"kind", "position"}, {"point", "tool_tip"}}});
  } else {
    s["tasks"] = json::array({{{"kind", "position"}, {"point", "tool_tip"}},
                              {{"kind", "position"}, {"point", "wrist"}}});
  }
  const double d = s["duration"].get<double>();
  s["intervals"] = json::array({{{"name", "I"}, {"start", 0}, {"end", 0.25 * d}},
                                {{"name", "A"}, {"start", 0.25 * d}, {"end", 0.9 * d}}});
  s["pushes"] =
      json::array({{{"interval", "A"},
                    {"link", 1 + g.index(7)},
                    {"point", {0, 0.05, 0}},
                    {"force", {g.uniform(-60, 60), g.uniform(-60, 60), g.uniform(-30, 30)}},
                    {"start", 0.25 * d},
                    {"end", 0.9 * d},
                    {"ramp", 0.1 * d}}});
  return s;
}

// Sets (or removes) one field somewhere in the schema.
void mutate(Gen& g, json& s) {
  static const std::vector<std::string> top = {
      "duration", "dt",     "q0",        "qd0",   "csv_every",   "name", "stack",
      "tasks",    "pushes", "intervals", "robot", "description", "bogus"};
  static const std::vector<std::pair<std::string, std::string>> nested = {
      {"null_space", "q_d"},         {"null_space", "stiffness"},    {"null_space", "damping"},
      {"observer", "gain"},          {"observer", "discretization"}, {"fallback", "enabled"},
      {"fallback", "tau_ext_limit"}, {"plant", "mass_scale"},        {"plant", "inertia_scale"},
      {"plant", "viscous_friction"}, {"plant", "coulomb_friction"},  {"plant", "solver_iterations"},
      {"plant", "tool_radius"},      {"platform", "enabled"},        {"platform", "gap_below_tip"},
      {"platform", "top_center"},    {"platform", "half_extents"},   {"platform", "stiffness"},
      {"platform", "friction"},      {"platform", "damping"},        {"plant", "bogus"}};
  static const std::vector<std::string> sensor = {
      "encoder_counts_per_rev", "q_noise",      "qd_noise", "force_noise",
      "one_cycle_delay",        "delay_cycles", "seed"};
  static const std::vector<std::string> task = {
      "kp", "kd", "x_d", "f_d", "kf_p", "kf_i", "kf_d", "integral_limit", "kind", "point", "label"};
  static const std::vector<std::string> push = {"interval", "link", "point", "force",
                                                "start",    "end",  "ramp"};
  static const std::vector<std::string> interval = {"name", "start", "end"};
  switch (g.index(7)) {
    case 0: {
      const std::string& k = g.pick(top);
      if (g.chance(0.2))
        s.erase(k);
      else
        s[k] = g.value();
      break;
    }
    case 1: {
      const auto& [o, k] = g.pick(nested);
      s[o][k] = g.value();
      break;
    }
    case 2:
      s["plant"]["sensor"][g.pick(sensor)] = g.value();
      break;
    case 3:
      if (s["tasks"].is_array() && !s["tasks"].empty())
        s["tasks"][static_cast<std::size_t>(g.index(static_cast<int>(s["tasks"].size())))]
         [g.pick(task)] = g.value();
      break;
    case 4:
      if (s["pushes"].is_array() && !s["pushes"].empty()) s["pushes"][0][g.pick(push)] = g.value();
      break;
    case 5:
      if (s["intervals"].is_array() && !s["intervals"].empty())
        s["intervals"][1][g.pick(interval)] = g.value();
      break;
    default: {  // a plausible element of q0
      if (s["q0"].is_array() && s["q0"].size() == 7)
        s["q0"][static_cast<std::size_t>(g.index(7))] = g.uniform(-3.5, 3.5);
      break;
    }
  }
}

std::string cli_extra(Gen& g) {
  switch (g.index(8)) {
    case 0:
      return "--check";
    case 1:
      return "--duration " + std::to_string(g.uniform(0.01, 0.3));
    case 2:
      return "--max-steps " + std::to_string(1 + g.index(300));
    case 3:
      return "--no-observer";
    case 4:
      return "--max-csv-bytes " + std::to_string(1000 + g.index(100000));
    case 5:
      return "--duration " + g.pick<std::string>({"0", "-1", "nan", "1e300", "x"});
    default:
      return "";
  }
}


TEST(Fuzz, RandomScenariosThroughTheCommandLine) {
  Gen g(kSeed);
  const auto d = test_dir("fuzz");
  std::map<int, int> codes;
  for (int i = 0; i < kCliRuns; ++i) {
    const std::string num = std::to_string(i);
    json s = base_scenario(g);
    const int n = g.index(4);  // 0: a valid scenario
    for (int m = 0; m < n; ++m) mutate(g, s);
    std::string text = s.dump();
    if (g.chance(0.08))
      text = text.substr(0, static_cast<std::size_t>(g.index(static_cast<int>(text.size()))));
    if (g.chance(0.05)) text.insert(1, "\"dt\": 0.001, ");  // maybe a duplicate key
    const auto file = write_file(d / ("s" + num + ".json"), text);
    const auto out = d / ("o" + num);
    const std::string extra = cli_extra(g);
    std::ostringstream cmd;
    cmd << "run '" << file.string() << "' --no-plots --out '" << out.string() << "' " << extra;
    const auto r = run_cli(cmd.str());
    std::ostringstream what_s;
    what_s << "run " << i << " (" << extra << "): " << text << "\n" << r.output;
    const std::string what = what_s.str();
    ASSERT_TRUE(r.exited) << "crashed: " << what;
    ++codes[r.code];
    EXPECT_TRUE(r.code == kExitOk || r.code == kExitUsage || r.code == kExitScenario ||
                r.code == kExitNonFinite || r.code == kExitCheck)
        << "exit " << r.code << ": " << what;
    if (r.code == kExitUsage) {
      EXPECT_FALSE(extra.empty()) << what;  // only the command line is at fault
    }
    if (r.code != kExitOk && r.code != kExitNonFinite && r.code != kExitCheck) continue;
    // A run happened: its summary and CSV are complete and say what happened.
    const json sum = json::parse(read_file(out / "summary.json"));
    const std::string status = sum["result"]["status"];
    const std::string csv = read_file(out / "timeseries.csv");
    EXPECT_EQ(csv.find("nan"), std::string::npos) << what;
    EXPECT_EQ(csv.find("inf"), std::string::npos) << what;
    EXPECT_EQ(static_cast<std::uintmax_t>(csv.size()), sum["csv"]["bytes"].get<std::uintmax_t>())
        << what;
    EXPECT_EQ(static_cast<long>(std::count(csv.begin(), csv.end(), '\n')),
              sum["csv"]["rows"].get<long>() + 1)
        << what;
    if (r.code == kExitOk) {
      EXPECT_TRUE(sum["result"]["complete"].get<bool>()) << what;
      EXPECT_NE(status, "non_finite") << what;
      if (extra == "--check") {
        EXPECT_EQ(status, "ok") << what;
      }
      EXPECT_NE(r.output.find("done"), std::string::npos) << what;
    } else if (r.code == kExitNonFinite) {
      EXPECT_EQ(status, "non_finite") << what;
      EXPECT_EQ(r.output.find("done"), std::string::npos) << what;
    } else {
      EXPECT_EQ(extra, "--check") << what;
      EXPECT_TRUE(status == "fallback" || status == "safe_hold") << what;
    }
  }
  // The mixture exercised both sides: valid runs and refused scenarios.
  EXPECT_GT(codes[kExitOk], 5);
  EXPECT_GT(codes[kExitScenario], 5);
  for (const auto& [c, k] : codes) std::printf("  exit %d: %d runs\n", c, k);
}

TEST(Fuzz, AbsurdScenariosInCodeAreNeverReportedAsSuccess) {
  Gen g(kSeed + 1);
  const auto d = test_dir("fuzz_lib");
  const Scenario c3 = load_scenario(scenario_path("case3"));
  std::map<std::string, int> seen;
  for (int i = 0; i < kLibraryRuns; ++i) {
    Scenario s = c3;
    s.duration = g.uniform(0.05, 0.3);
    for (Push& p : s.pushes) {
      p.t_start = g.uniform(0, s.duration);
      p.t_end = p.t_start + g.uniform(0.01, 0.2);
      p.ramp = 0;
      p.force = Vec3(g.uniform(-1, 1), g.uniform(-1, 1), g.uniform(-1, 1)) *
                std::pow(10.0, g.uniform(0, 308));
      if (g.chance(0.3)) p.point = Vec3::Constant(std::pow(10.0, g.uniform(0, 308)));
    }
    if (g.chance(0.3)) s.plant.mismatch.mass_scale = std::pow(10.0, g.uniform(-6, 6));
    if (g.chance(0.3)) s.plant.mismatch.viscous = Vec7::Constant(std::pow(10.0, g.uniform(-3, 6)));
    if (g.chance(0.3)) s.tasks[0].kp = Vec3::Constant(std::pow(10.0, g.uniform(0, 12)));
    if (g.chance(0.2)) s.observer_gain = std::pow(10.0, g.uniform(0, 8));
    RunOptions ro;
    ro.plots = false;
    ro.progress = false;
    const std::string num = std::to_string(i);
    ro.out_dir = d / ("o" + num);
    json sum;
    try {
      sum = run_scenario(s, ro);
    } catch (const ScenarioError&) {  // e.g. the controller refuses the configuration
      ++seen["scenario error"];
      continue;
    }
    const std::string status = sum["result"]["status"];
    ++seen[status];
    EXPECT_TRUE(all_finite(sum)) << i << ": " << sum["result"].dump();
    const bool complete = sum["result"]["complete"].get<bool>();
    EXPECT_EQ(complete, status != "non_finite" && status != "plant_limit") << i;
    EXPECT_EQ(run_exit_code(sum, false) == kExitOk, complete) << i;
    const std::string csv = read_file(ro.out_dir / "timeseries.csv");
    EXPECT_EQ(csv.find("nan"), std::string::npos) << i;
    EXPECT_EQ(csv.find("inf"), std::string::npos) << i;
  }
  EXPECT_GT(seen["non_finite"], 0);  // the mixture reaches the non-finite path
  for (const auto& [st, k] : seen) std::printf("  %s: %d runs\n", st.c_str(), k);
}

}  // namespace
}  // namespace lwrctl::sim
