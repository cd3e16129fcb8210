// The simulator never reports a wrong or missing result as success (issue 8, section 3):
// every finding of the hostile test of the runner is a case here. It runs the
// lwrctl-sim executable (LWRCTL_SIM_EXE) like a user would, and the library where the
// command line cannot reach (a non-finite run, which the scenario validation prevents).
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "cli_support.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;
using test::all_finite;
using test::read_file;
using test::replace;
using test::run_cli;
using test::test_dir;
using test::write_file;

// Case III, 0.4 s: I, then one 10 N push on the upper arm in A.
const char* kBase = R"({"name": "robust", "stack": "CaseIII", "duration": 0.4, "dt": 0.001,
  "q0": [0, "pi/6", 0, "-pi/2", 0, "pi/3", 0],
  "tasks": [{"kind": "position", "point": "tool_tip"}, {"kind": "position", "point": "wrist"}],
  "intervals": [{"name": "I", "start": 0, "end": 0.1}, {"name": "A", "start": 0.1, "end": 0.3}],
  "pushes": [{"interval": "A", "link": 3, "point": [0, 0.1, 0], "force": [0, 10, 0], "start": 0.1, "end": 0.3,
              "ramp": 0.05}]})";

// Case I, 0.3 s, tip 5 mm above the platform.
const char* kBaseForce = R"({"name": "robust1", "stack": "CaseI", "duration": 0.3,
  "q0": [0, "pi/6", 0, "-pi/2", 0, "pi/3", 0],
  "tasks": [{"kind": "force", "point": "tool_tip", "f_d": -5}, {"kind": "position", "point": "tool_tip"},
            {"kind": "position", "point": "wrist"}],
  "platform": {"enabled": true, "gap_below_tip": 0.005}})";

std::string args(const std::filesystem::path& scenario, const std::filesystem::path& out,
                 const std::string& extra = "") {
  return "run '" + scenario.string() + "' --no-plots --out '" + out.string() + "' " + extra;
}

TEST(Robust, NonFiniteRunIsStoppedAndNeverReportedAsSuccess) {
  const auto d = test_dir("nonfinite");
  // The scenario files cannot ask for this any more (next test); a Scenario built in
  // code still can, and the runner must catch it.
  for (const char* what : {"force", "point"}) {
    Scenario sc = load_scenario(write_file(d / "base.json", kBase));
    sc.pushes[0].link = 7;  // at the tool: the huge push reaches every joint
    if (std::string(what) == "force")
      sc.pushes[0].force = Vec3(0, 1e308, 0);
    else
      sc.pushes[0].point = Vec3(0, 1e308, 0);
    RunOptions ro;
    ro.plots = false;
    ro.progress = false;
    ro.out_dir = d / what;
    const json s = run_scenario(sc, ro);
    const json& r = s["result"];
    // The push throws the plant to Bullet's velocity clamp before anything becomes
    // non-finite (issue 18: that is a stop too), or straight to non-finite values.
    const std::string st = r["status"];
    EXPECT_TRUE(st == "non_finite" || st == "plant_limit") << what << ": " << r.dump();
    EXPECT_FALSE(r["complete"].get<bool>()) << what;
    EXPECT_LT(r["steps"].get<long>(), r["steps_planned"].get<long>()) << what;
    ASSERT_TRUE(r[st].is_object()) << what;
    EXPECT_GE(r[st]["t"].get<double>(), 0.1) << what;  // in the push, not before
    const int code = st == "non_finite" ? kExitNonFinite : kExitPlantLimit;
    EXPECT_EQ(run_exit_code(s, false), code) << what;
    EXPECT_EQ(run_exit_code(s, true), code) << what;
    EXPECT_TRUE(all_finite(s)) << what;  // every reported number comes from finite data
    // The window of the push ran out of data: it is reported as such, not as 0 error.
    const json& all = s["tasks"][0]["windows"]["all"];
    EXPECT_TRUE(all["rms"].is_number()) << what;
    EXPECT_EQ(all["n"].get<long>(), r["samples"].get<long>()) << what;
    const std::string csv = read_file(ro.out_dir / "timeseries.csv");
    EXPECT_EQ(csv.find("nan"), std::string::npos) << what;
    EXPECT_EQ(csv.find("inf"), std::string::npos) << what;
    const json on_disk = json::parse(read_file(ro.out_dir / "summary.json"));
    EXPECT_EQ(on_disk["result"]["status"], st) << what;
  }
}

TEST(Robust, AbsurdPushesAreScenarioErrorsWithTheRange) {
  const auto d = test_dir("absurd_push");
  const auto f = write_file(d / "f.json", replace(kBase, "[0, 10, 0]", "[0, 1e308, 0]"));
  auto r = run_cli(args(f, d / "out"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("'pushes[0].force'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("accepted range"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("done"), std::string::npos) << r.output;
  const auto p = write_file(d / "p.json", replace(kBase, "[0, 0.1, 0]", "[0, 1e308, 0]"));
  r = run_cli(args(p, d / "out"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("'pushes[0].point[1]'"), std::string::npos) << r.output;
}

TEST(Robust, UnwritableOutputsAreErrors) {
  const auto d = test_dir("unwritable");
  const auto f = write_file(d / "s.json", kBase);
  // summary.json cannot be written: its path is a folder.
  std::filesystem::create_directories(d / "a" / "summary.json");
  auto r = run_cli(args(f, d / "a"));
  EXPECT_EQ(r.code, kExitOutput) << r.output;
  EXPECT_NE(r.output.find("summary.json"), std::string::npos) << r.output;
  // The CSV goes to a full device.
  std::filesystem::create_directories(d / "b");
  std::filesystem::create_symlink("/dev/full", d / "b" / "timeseries.csv");
  r = run_cli(args(f, d / "b"));
  EXPECT_EQ(r.code, kExitOutput) << r.output;
  EXPECT_NE(r.output.find("timeseries.csv"), std::string::npos) << r.output;
  // The output folder is a file.
  write_file(d / "c", "x");
  r = run_cli(args(f, d / "c"));
  EXPECT_EQ(r.code, kExitOutput) << r.output;
  // The demo's table.md is a folder.
  std::filesystem::create_directories(d / "demo" / "table.md");
  r = run_cli("demo --no-plots --cases case3 --duration 0.05 --out '" + (d / "demo").string() +
              "'");
  EXPECT_EQ(r.code, kExitOutput) << r.output;
  EXPECT_NE(r.output.find("table.md"), std::string::npos) << r.output;
  // A plot that cannot be written (requested: no --no-plots).
  std::filesystem::create_directories(d / "plots" / "tasks.png");
  r = run_cli("run '" + f.string() + "' --out '" + (d / "plots").string() + "'");
  EXPECT_EQ(r.code, kExitOutput) << r.output;
  EXPECT_NE(r.output.find("plotting failed"), std::string::npos) << r.output;
  // and the same run with writable outputs succeeds (the failures above are the outputs).
  r = run_cli(args(f, d / "ok"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
}

struct BadCase {
  const char* name;
  const char* base;
  const char* from;
  std::string to;
  const char* field;      // the message names it
  const char* also = "";  // and says this (e.g. the accepted range)
};

TEST(Robust, InvalidScenariosExit3NamingTheFieldAndTheRange) {
  const auto d = test_dir("invalid");
  const auto not_json = write_file(d / "robot.json", "this is not JSON");
  const std::vector<BadCase> bad = {
      {"q0_beyond_limits", kBase, R"("pi/6", 0, "-pi/2")", R"(2.5, 0, "-pi/2")", "'q0[1]'",
       "accepted range"},
      {"q0_text", kBase, R"([0, "pi/6", 0, "-pi/2", 0, "pi/3", 0])", R"("pi")", "'q0'",
       "array of 7"},
      {"qd0", kBase, R"("dt": 0.001,)", R"("dt": 0.001, "qd0": [100, 0, 0, 0, 0, 0, 0],)",
       "'qd0[0]'", "accepted range"},
      {"encoder_tiny", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"encoder_counts_per_rev": 1e-320}},)",
       "'plant.sensor.encoder_counts_per_rev'", "whole number"},
      {"delay_too_long", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"delay_cycles": 6}},)", "'plant.sensor.delay_cycles'",
       "from 0 to 5"},
      {"delay_fraction", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"delay_cycles": 1.5}},)", "'plant.sensor.delay_cycles'",
       "whole number"},
      {"delay_both_spellings", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"delay_cycles": 2, "one_cycle_delay": true}},)",
       "'plant.sensor.one_cycle_delay'", "either"},
      {"encoder_half", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"encoder_counts_per_rev": 0.5}},)",
       "'plant.sensor.encoder_counts_per_rev'", "whole number"},
      {"noise", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"q_noise": 1e300}},)", "'plant.sensor.q_noise'",
       "accepted range"},
      {"robot_not_json", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "robot": ")" + not_json.string() + "\",", "'robot'",
       "cannot use the robot parameter file"},
      {"dt_tiny", kBase, R"("dt": 0.001)", R"("dt": 1e-300)", "'dt'",
       "1e-300 s is outside the accepted range"},
      {"dt_small", kBase, R"("dt": 0.001)", R"("dt": 1e-8)", "'dt'", "[1e-05, 0.01] s"},
      {"ten_hours", kBase, R"("duration": 0.4)", R"("duration": 36000)", "'duration'",
       "--max-steps"},
      {"force_field_on_position", kBase, R"({"kind": "position", "point": "tool_tip"})",
       R"({"kind": "position", "point": "tool_tip", "f_d": -5})", "'tasks[0].f_d'",
       "only force tasks"},
      {"position_field_on_force", kBaseForce, R"("f_d": -5})", R"("f_d": -5, "kp": 100})",
       "'tasks[0].kp'", ""},
      {"duplicate_key", kBase, R"("duration": 0.4,)", R"("duration": 0.4, "duration": 5,)",
       "'duration'", "twice"},
      {"duplicate_nested", kBase, R"("force": [0, 10, 0],)",
       R"("force": [0, 10, 0], "force": [0, 99, 0],)", "'pushes[0].force'", "twice"},
      {"no_such_interval", kBase, R"("interval": "A")", R"("interval": "Q")",
       "'pushes[0].interval'", "intervals: I, A"},
      {"push_after_run", kBase, R"("start": 0.1, "end": 0.3,)", R"("start": 0.5, "end": 0.6,)",
       "'pushes[0].start'", "accepted range"},
      {"push_outside_interval", kBase, R"("start": 0.1, "end": 0.3,)",
       R"("start": 0.05, "end": 0.3,)", "'pushes[0].start'", "within its interval A"},
      {"gap_above_tip", kBaseForce, R"("gap_below_tip": 0.005)", R"("gap_below_tip": -0.01)",
       "'platform.gap_below_tip'", "accepted range"},
      {"top_above_tip", kBaseForce, R"("gap_below_tip": 0.005)",
       R"("top_center": [-0.5378, 0, 0.9])", "'platform.top_center'", "above the tool tip"},
      {"mass_scale", kBase, R"("dt": 0.001,)", R"("dt": 0.001, "plant": {"mass_scale": 1e-300},)",
       "'plant.mass_scale'", "accepted range"},
      {"name_escapes", kBase, R"("name": "robust")", R"("name": "../escape")", "'name'",
       "output folder"},
      {"interval_after_run", kBase, R"({"name": "A", "start": 0.1, "end": 0.3})",
       R"({"name": "A", "start": 0.1, "end": 0.3}, {"name": "Z", "start": 0.5, "end": 0.6})",
       "'intervals[2].start'", "accepted range"},
      {"interval_reserved", kBase, R"({"name": "I", "start": 0, "end": 0.1})",
       R"({"name": "all", "start": 0, "end": 0.1})", "'intervals[0].name'", ""},
      {"observer_gain", kBase, R"("dt": 0.001,)", R"("dt": 0.001, "observer": {"gain": 1e9},)",
       "'observer.gain'", "accepted range"},
      // Issue 18: the sensor glitches, the plant's per-link masses, the stated sensor model,
      // the loop design, the impacts' directions.
      {"glitch_joint", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"glitches": [{"time": 0.1, "joint": 8, "channel": "q", "size": 0.1}]}},)",
       "'plant.sensor.glitches[0].joint'", "1..7"},
      {"glitch_channel", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"glitches": [{"time": 0.1, "joint": 2, "channel": "f", "size": 0.1}]}},)",
       "'plant.sensor.glitches[0].channel'", "\"q\" or \"qd\""},
      {"glitch_after_run", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"glitches": [{"time": 9, "joint": 2, "channel": "q", "size": 0.1}]}},)",
       "'plant.sensor.glitches[0].time'", "accepted range"},
      {"glitch_size", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"glitches": [{"time": 0.1, "joint": 2, "channel": "q", "size": 1e300}]}},)",
       "'plant.sensor.glitches[0].size'", "accepted range"},
      {"link_mass_scale", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"link_mass_scale": [1, 1, 1, 1, 1, 1, 1e-9]},)",
       "'plant.link_mass_scale", "accepted range"},
      {"force_bias", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "plant": {"sensor": {"force_bias": [1e9, 0, 0]}},)",
       "'plant.sensor.force_bias", "accepted range"},
      {"stated_noise", kBase, R"("dt": 0.001,)", R"("dt": 0.001, "sensing": {"q_noise": 1},)",
       "'sensing.q_noise'", "accepted range"},
      {"loop_delay", kBase, R"("dt": 0.001,)",
       R"("dt": 0.001, "loop_design": {"delay_cycles": 4},)", "'loop_design.delay_cycles'",
       "from 0 to 3"},
  };
  for (const BadCase& b : bad) {
    const auto f = write_file(d / (std::string(b.name) + ".json"), replace(b.base, b.from, b.to));
    const auto r = run_cli(args(f, d / "out"), d);
    EXPECT_EQ(r.code, kExitScenario) << b.name << ": " << r.output;
    EXPECT_NE(r.output.find(b.field), std::string::npos) << b.name << ": " << r.output;
    EXPECT_NE(r.output.find(b.also), std::string::npos) << b.name << ": " << r.output;
    EXPECT_EQ(r.output.find("0.000000"), std::string::npos) << b.name << ": " << r.output;
  }
  // A folder as the scenario path.
  const auto r = run_cli(args(d, d / "out"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("is a folder"), std::string::npos) << r.output;
  // The "../" name with the default output folder (out/NAME_obs): refused, nothing written.
  const auto sub = d / "cwd";
  std::filesystem::create_directories(sub);
  const auto esc = write_file(d / "escape.json",
                              replace(kBase, R"("name": "robust")", R"("name": "../escape")"));
  const auto e = run_cli("run '" + esc.string() + "' --no-plots", sub);
  EXPECT_EQ(e.code, kExitScenario) << e.output;
  EXPECT_TRUE(std::filesystem::is_empty(sub));
  EXPECT_FALSE(std::filesystem::exists(d / "out"));
}

// Issue 18: a plant that leaves the physics it models (Bullet's velocity clamp, the joint
// limits) is never a result: it stops there, exit 8, summary.json says where and which.
TEST(Robust, PlantLeavingItsLimitsIsNeverOk) {
  const auto d = test_dir("plant_limit");
  // Joint 1 starts 5 mrad inside its limit, moving towards it at its velocity limit: no
  // torque the drives have stops it in time (at least 11 mrad at 176 N m).
  const auto f = write_file(
      d / "s.json", replace(replace(kBase, R"([0, "pi/6", 0, "-pi/2", 0, "pi/3", 0])",
                                    R"([2.962, "pi/6", 0, "-pi/2", 0, "pi/3", 0])"),
                            R"("dt": 0.001,)", R"("dt": 0.001, "qd0": [1.9, 0, 0, 0, 0, 0, 0],)"));
  const auto r = run_cli(args(f, d / "o"));
  EXPECT_EQ(r.code, kExitPlantLimit) << r.output;
  EXPECT_NE(r.output.find("beyond its limit"), std::string::npos) << r.output;
  const json s = json::parse(read_file(d / "o" / "summary.json"));
  EXPECT_EQ(s["result"]["status"], "plant_limit") << s["result"].dump();
  EXPECT_FALSE(s["result"]["complete"].get<bool>());
  EXPECT_NE(s["result"]["plant_limit"]["what"].get<std::string>().find("joint 1"),
            std::string::npos);
}

// Issue 18: the plant's viscous friction is integrated stably over the whole accepted range
// (explicitly, joint 7 diverged above about 0.38 N m s/rad), and summary.json records the
// sensor model, the stated one and the glitches.
TEST(Robust, ViscousFrictionOverItsWholeRangeIsStable) {
  const auto d = test_dir("viscous");
  const auto f = write_file(
      d / "s.json",
      replace(kBase, R"("dt": 0.001,)",
              R"("dt": 0.001, "plant": {"viscous_friction": [100, 100, 100, 100, 100, 100, 100],
                 "sensor": {"q_noise": 1e-4, "glitches": [{"time": 0.2, "joint": 3, "channel": "qd", "size": 2}]}},)"));
  const auto r = run_cli(args(f, d / "o"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
  const json s = json::parse(read_file(d / "o" / "summary.json"));
  EXPECT_EQ(s["result"]["status"], "ok") << s["result"].dump();
  EXPECT_LT(s["safety"]["peak_velocity"]["ratio_to_limit"].get<double>(), 0.5)
      << s["safety"].dump();
  EXPECT_EQ(s["plant"]["sensor"]["q_noise"].get<double>(), 1e-4);
  EXPECT_EQ(s["plant"]["sensor"]["glitches"].size(), 1u);
  EXPECT_EQ(s["sensing"]["q_noise"].get<double>(), 2e-4);  // the firmware's default model
  EXPECT_TRUE(s["loop_design"]["shaping"].get<bool>());
}

// Issue 18, the small ones: messages name the option given, ordinary errors are not
// "internal errors", and options that would silently do nothing are refused.
TEST(Robust, OptionErrorsNameTheOptionAndAreNoInternalErrors) {
  const auto d = test_dir("option_errors");
  const auto f = write_file(d / "s.json", kBase);
  auto r = run_cli(args(f, d / "o", "--transport canopen --drive-fault-at 0"));
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("--drive-fault-at"), std::string::npos) << r.output;
  r = run_cli(args(f, d / "o", "--transport canopen --drive-fault-at 5"));  // the run is 0.4 s
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("not before the end of the run"), std::string::npos) << r.output;
  r = run_cli("collisions --window 0 --count 1");
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("--window"), std::string::npos) << r.output;
  r = run_cli("collisions --count 2 --trace-index 5 --no-false-alarms --out '" +
              (d / "c").string() + "'");
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("--trace-index"), std::string::npos) << r.output;
  r = run_cli("collisions --count 1 --pushes 0 --no-false-alarms --out /dev/full/x");
  EXPECT_EQ(r.code, kExitOutput) << r.output;
  r = run_cli("robustness --count 0");
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("--count"), std::string::npos) << r.output;
  // An impact direction that normalizes to nothing, and a point off the link's surface.
  const std::string impact =
      R"("impacts": [{"link": 4, "point": [0.06, 0, 0.12], "direction": [1e300, 0, 0],
      "speed": 1, "mass": 2, "radius": 0.04, "time": 0.2}],)";
  const auto g =
      write_file(d / "i.json", replace(kBase, R"("dt": 0.001,)", R"("dt": 0.001, )" + impact));
  r = run_cli(args(g, d / "o"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("impacts[0].direction"), std::string::npos) << r.output;
  const auto h = write_file(d / "p.json",
                            replace(replace(kBase, R"("dt": 0.001,)", R"("dt": 0.001, )" + impact),
                                    "[1e300, 0, 0]", "[0.5, 0, -0.866]"));
  const auto h2 =
      write_file(d / "p2.json", replace(read_file(h), "[0.06, 0, 0.12]", "[0.3, 0, 0.12]"));
  r = run_cli(args(h2, d / "o"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("from the surface of link 4"), std::string::npos) << r.output;
  r = run_cli(args(h, d / "o"));  // the point on the forearm's surface (impact_link4.json)
  EXPECT_EQ(r.code, kExitOk) << r.output;
}

// Options that would be ignored or would count twice are refused (exit 2, naming them):
// an option given twice, a seed given twice, --seed with --seeds, the study's options
// with --trace, the window's with no window, the estimator's scale with no estimator,
// and sensor values the study cannot state to the controller.
TEST(Robust, RepeatedAndIgnoredOptionsAreRefused) {
  const auto d = test_dir("ignored_options");
  const auto f = write_file(d / "s.json", kBase);
  const std::pair<std::string, std::string> cases[] = {
      {args(f, d / "o", "--duration 0.1 --duration 0.2"), "--duration is given twice"},
      {args(f, d / "o", "--transport canopen --transport direct"), "--transport is given twice"},
      {"collisions --count 1 --count 2", "--count is given twice"},
      {"collisions --count 1 --seeds 2,2", "seed 2 is given twice"},
      {"collisions --count 1 --seeds 1..3 --tuning-seeds 1,1", "seed 1 is given twice"},
      {"collisions --count 1 --seed 3 --seeds 2,4", "--seed and --seeds"},
      {"collisions --trace case1 --count 5", "--count does not apply"},
      {"collisions --count 1 --derived-window-levels", "--derived-window-levels needs"},
      {"collisions --count 1 --velocity-window-baseline 4", "--velocity-window-baseline needs"},
      {"collisions --count 1 --sensor-delay 4", "--sensor-delay"},
      {"collisions --count 1 --encoder-counts 300", "--encoder-counts"},
      {"robustness --count 1 --estimator-scale 5", "--estimator-scale needs --estimator on"},
  };
  for (const auto& [cmd, what] : cases) {
    const auto r = run_cli(cmd);
    EXPECT_EQ(r.code, kExitUsage) << cmd << ": " << r.output;
    EXPECT_NE(r.output.find(what), std::string::npos) << cmd << ": " << r.output;
  }
}

// A cycle longer than 1 ms: the firmware's default joint dampings are below its bound
// d >= 4 dt k there; the error names the joint's gain to raise (not the task gains), and
// the scenario can set it.
TEST(Robust, LongerCyclesNameTheJointGainToRaise) {
  const auto d = test_dir("longer_cycle");
  const auto f = write_file(d / "s.json", replace(kBase, R"("dt": 0.001,)", R"("dt": 0.0015,)"));
  auto r = run_cli(args(f, d / "o", "--duration 0.05"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("field 'fallback.damping[6]'"), std::string::npos) << r.output;
  const auto g = write_file(
      d / "g.json", replace(read_file(f), R"("dt": 0.0015,)",
                            R"("dt": 0.0015, "fallback": {"damping": [5, 5, 3, 3, 1, 1, 0.4]},)"));
  r = run_cli(args(g, d / "o", "--duration 0.05"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
  const auto h = write_file(d / "h.json", replace(read_file(g), R"("dt": 0.0015,)",
                                                  R"("dt": 0.0015, "collision": {"enabled": false,
                                "hold_damping": [12, 12, 6, 6, 2, 1.5, 0.1]},)"));
  r = run_cli(args(h, d / "o", "--duration 0.05"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("field 'collision.hold_damping[6]'"), std::string::npos) << r.output;
}

TEST(Robust, RunLimitsAreStatedAndOverridable) {
  const auto d = test_dir("limits");
  const auto f = write_file(d / "s.json", kBase);  // 400 steps
  auto r = run_cli(args(f, d / "o", "--max-steps 100"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("at most 100 steps"), std::string::npos) << r.output;
  r = run_cli(args(f, d / "o", "--max-steps 400"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
  r = run_cli(args(f, d / "o", "--max-csv-bytes 10000"));
  EXPECT_EQ(r.code, kExitScenario) << r.output;
  EXPECT_NE(r.output.find("'csv_every'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--max-csv-bytes"), std::string::npos) << r.output;
  // The bound is an upper bound: the CSV written stays within it.
  r = run_cli(args(f, d / "o", "--max-csv-bytes 300000"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
  EXPECT_LE(std::filesystem::file_size(d / "o" / "timeseries.csv"), 300000u);
  // Ten hours at 1 kHz: refused before anything is written, also from --duration.
  r = run_cli(args(f, d / "ten_h", "--duration 36000"));
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("--max-steps"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(d / "ten_h"));
  r = run_cli(args(f, d / "o", "--duration 1e300"));
  EXPECT_EQ(r.code, kExitUsage) << r.output;
  EXPECT_NE(r.output.find("1e+300"), std::string::npos) << r.output;
  EXPECT_LT(r.output.size(), 400u) << r.output;  // no 300-digit number
  for (const char* bad : {"--max-steps 0", "--max-steps abc", "--max-steps -5",
                          "--max-csv-bytes 1.5", "--max-steps 99999999999999999999999"}) {
    r = run_cli(args(f, d / "o", bad));
    EXPECT_EQ(r.code, kExitUsage) << bad << ": " << r.output;
  }
}

TEST(Robust, WindowsWithoutSamplesAreNoDataNotZeroError) {
  const auto d = test_dir("nodata");
  const auto f = write_file(d / "s.json", kBase);
  // --duration 0.05 ends the run before interval A and its push.
  const auto r = run_cli(args(f, d / "o", "--duration 0.05"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
  EXPECT_NE(r.output.find("no data"), std::string::npos) << r.output;  // the note
  const json s = json::parse(read_file(d / "o" / "summary.json"));
  for (const json& t : s["tasks"]) {
    EXPECT_EQ(t["windows"]["A"]["n"].get<long>(), 0);
    EXPECT_TRUE(t["windows"]["A"]["rms"].is_null());
    EXPECT_TRUE(t["windows"]["A"]["max"].is_null());
    EXPECT_GT(t["windows"]["I"]["n"].get<long>(), 0);
    EXPECT_TRUE(t["windows"]["I"]["rms"].is_number());
  }
  EXPECT_TRUE(s["observer"]["windows"]["A"]["rms_error"].is_null());
  EXPECT_TRUE(s["null_space"]["windows"]["A"]["max_deviation"].is_null());
  EXPECT_FALSE(s["pushes"][0]["in_run"].get<bool>());
  // and the demo table says so.
  const std::string table = comparison_table({{s, s}});
  EXPECT_NE(table.find("| A | no data | no data | n/a |"), std::string::npos) << table;
}

TEST(Robust, DisabledPlatformNeedsNoPosition) {
  const auto d = test_dir("platform_off");
  const auto f = write_file(
      d / "s.json",
      replace(kBase, R"("dt": 0.001,)", R"("dt": 0.001, "platform": {"enabled": false},)"));
  const auto r = run_cli(args(f, d / "o"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
}

TEST(Robust, ForceTaskWithoutContactReportsNoSettleTime) {
  // The platform is off: the force never settles. That is null, not a -1 time.
  const auto d = test_dir("no_contact");
  const auto f = write_file(
      d / "s.json",
      replace(kBaseForce, R"({"enabled": true, "gap_below_tip": 0.005})", R"({"enabled": false})"));
  const auto r = run_cli(args(f, d / "o"));
  EXPECT_EQ(r.code, kExitOk) << r.output;
  const json s = json::parse(read_file(d / "o" / "summary.json"));
  EXPECT_TRUE(s["force"]["contact_time"].is_null()) << s["force"].dump();
  EXPECT_TRUE(s["force"]["settle_time_0p1N"].is_null()) << s["force"].dump();
  EXPECT_TRUE(s["force"]["final_error"].is_number());
}

TEST(Robust, FallbackAndSafeHoldAreReportedAndFailTheCheck) {
  const auto d = test_dir("fallback");
  // The 10 N push gives |tau_ext| up to 1.5 N m: a 1 N m fallback limit engages it.
  const auto f = write_file(
      d / "fb.json",
      replace(kBase, R"("dt": 0.001,)", R"("dt": 0.001, "fallback": {"tau_ext_limit": 1},)"));
  auto r = run_cli(args(f, d / "fb"));
  EXPECT_EQ(r.code, kExitOk) << r.output;  // reported, not an error unless asked
  EXPECT_NE(r.output.find("FALLBACK"), std::string::npos) << r.output;
  json s = json::parse(read_file(d / "fb" / "summary.json"));
  EXPECT_EQ(s["result"]["status"], "fallback") << s["result"].dump();
  EXPECT_GT(s["result"]["fallback"]["cycles"].get<long>(), 0);
  r = run_cli(args(f, d / "fb", "--check"));
  EXPECT_EQ(r.code, kExitCheck) << r.output;
  // 1000 N on the forearm with the fallback off drives the arm out of the input guard's
  // range: safe hold.
  const std::string big =
      replace(replace(kBase, "[0, 10, 0]", "[0, 1000, 0]"), R"("link": 3)", R"("link": 4)");
  const auto h = write_file(
      d / "sh.json",
      replace(big, R"("dt": 0.001,)", R"("dt": 0.001, "fallback": {"enabled": false},)"));
  r = run_cli(args(h, d / "sh"));
  s = json::parse(read_file(d / "sh" / "summary.json"));
  EXPECT_EQ(s["result"]["status"], "safe_hold") << s["result"].dump() << r.output;
  EXPECT_NE(r.output.find("SAFE HOLD"), std::string::npos) << r.output;
  r = run_cli(args(h, d / "sh", "--check"));
  EXPECT_EQ(r.code, kExitCheck) << r.output;
}

TEST(Robust, TableMarksRunsThatDidNotEndOk) {
  const auto d = test_dir("table_marks");
  const auto f = write_file(d / "s.json", kBase);
  ASSERT_EQ(run_cli(args(f, d / "o")).code, kExitOk);
  const json ok = json::parse(read_file(d / "o" / "summary.json"));
  json bad = ok;
  bad["observer_compensation"] = false;
  bad["result"]["status"] = "fallback";
  bad["result"]["fallback"] = {{"first_time", 0.25}, {"cycles", 12}};
  const std::string table = comparison_table({{ok, bad}});
  EXPECT_NE(table.find("mm [fallback] |"), std::string::npos) << table;
  EXPECT_NE(
      table.find("robust without observer: fallback (section 5.4) from t = 0.2500 s (12 cycles)"),
      std::string::npos)
      << table;
  // An "ok" pair has neither marks nor notes.
  const std::string clean = comparison_table({{ok, ok}});
  EXPECT_EQ(clean.find('['), std::string::npos) << clean;
  EXPECT_EQ(clean.find("did not end"), std::string::npos) << clean;
}

TEST(Robust, HelpDocumentsTheExitCodesAndLimits) {
  const auto r = run_cli("--help");
  EXPECT_EQ(r.code, kExitOk);
  EXPECT_NE(r.output.find("exit codes"), std::string::npos) << r.output;
  for (const char* c : {"\n  0  ", "\n  1  ", "\n  2  ", "\n  3  ", "\n  4  ", "\n  5  ", "\n  6  ",
                        "--check", "--max-steps", "--max-csv-bytes"})
    EXPECT_NE(r.output.find(c), std::string::npos) << c;
}

}  // namespace
}  // namespace lwrctl::sim
