// Scenario files: the shipped ones parse; malformed ones give a clear error naming the
// field and a non-zero exit of lwrctl-sim, never a crash.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sys/wait.h>

#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim {
namespace {

std::filesystem::path write_temp(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / ("lwrctl_scenario_" + name + ".json");
  std::ofstream(p) << text;
  return p;
}

TEST(Scenario, ShippedFilesParseWithThePapersNumbers) {
  const Scenario c1 = load_scenario(scenario_path("case1"));
  EXPECT_EQ(c1.stack, StackKind::kCaseI);
  EXPECT_NEAR(c1.q0[1], M_PI / 6, 1e-15);
  EXPECT_NEAR(c1.q0[3], -M_PI / 2, 1e-15);
  EXPECT_NEAR(c1.q0[5], M_PI / 3, 1e-15);
  EXPECT_EQ(c1.tasks[0].f_d, -5.0);
  EXPECT_EQ(c1.tasks[1].x_d[0], -0.5378);
  EXPECT_TRUE(c1.plant.platform.enabled);
  const Scenario c2 = load_scenario(scenario_path("case2"));
  EXPECT_NEAR(c2.q0[4], M_PI / 6, 1e-15);
  EXPECT_NEAR(c2.q0[5], -M_PI / 3, 1e-15);
  const Scenario c3 = load_scenario(scenario_path("case3"));
  int d_pushes = 0;
  for (const Push& p : c3.pushes) d_pushes += p.interval == "D";
  EXPECT_EQ(d_pushes, 2);  // two consecutive pushes in the last interval
}

const char* kGood = R"({"stack": "CaseIII", "q0": [0, "pi/6", 0, "-pi/2", 0, "pi/3", 0],
  "tasks": [{"kind": "position", "point": "tool_tip"}, {"kind": "position", "point": "wrist"}],
  "pushes": [{"interval": "A", "link": 3, "force": [0, 10, 0], "start": 1, "end": 2}]})";

struct Bad {
  const char* name;
  std::string text;
  const char* must_mention;
};

std::string replace(std::string s, const std::string& from, const std::string& to) {
  s.replace(s.find(from), from.size(), to);
  return s;
}

TEST(Scenario, MalformedFilesNameTheField) {
  EXPECT_NO_THROW(load_scenario(write_temp("good", kGood)));
  const std::vector<Bad> bad = {
      {"syntax", "{\"stack\": ", "not valid JSON"},
      {"no_q0", replace(kGood, R"("q0": [0, "pi/6", 0, "-pi/2", 0, "pi/3", 0],)", ""), "'q0'"},
      {"short_q0", replace(kGood, R"([0, "pi/6", 0, "-pi/2", 0, "pi/3", 0])", "[0, 1]"), "'q0'"},
      {"bad_angle", replace(kGood, R"("pi/6")", R"("pie/6")"), "'q0[1]'"},
      {"stack", replace(kGood, "CaseIII", "CaseIV"), "'stack'"},
      {"task_kind", replace(kGood, R"({"kind": "position", "point": "wrist"})", R"({"kind": "force", "point": "wrist"})"),
       "'tasks[1].kind'"},
      {"force", replace(kGood, "[0, 10, 0]", "[0, 10]"), "'pushes[0].force'"},
      {"link", replace(kGood, R"("link": 3)", R"("link": 9)"), "'pushes[0].link'"},
      {"times", replace(kGood, R"("end": 2)", R"("end": 0.5)"), "'pushes[0].end'"},
      {"typo", replace(kGood, R"("pushes")", R"("pushez")"), "'pushez'"},
      // Wrong types, bad numbers and values a cast would silently mangle (csv_every 0.5
      // used to reach `k % 0`: SIGFPE).
      {"q0_type", replace(kGood, R"([0, "pi/6", 0, "-pi/2", 0, "pi/3", 0])", R"({"a": 1})"), "'q0'"},
      {"tasks_type",
       replace(kGood, R"([{"kind": "position", "point": "tool_tip"}, {"kind": "position", "point": "wrist"}])", "3"),
       "'tasks'"},
      {"negative_dt", replace(kGood, R"("stack")", R"("dt": -0.001, "stack")"), "'dt'"},
      {"text_dt", replace(kGood, R"("stack")", R"("dt": "fast", "stack")"), "'dt'"},
      {"nan_text", replace(kGood, R"("pi/6")", R"("nan")"), "'q0[1]'"},
      {"nan_literal", replace(kGood, R"("pi/6")", "NaN"), "not valid JSON"},
      {"overflow", replace(kGood, R"("pi/6")", "1e400"), "not valid JSON"},
      {"short_run", replace(kGood, R"("stack")", R"("duration": 1e-5, "stack")"), "'duration'"},
      {"csv_every", replace(kGood, R"("stack")", R"("csv_every": 0.5, "stack")"), "'csv_every'"},
      {"csv_every_huge", replace(kGood, R"("stack")", R"("csv_every": 1e30, "stack")"), "'csv_every'"},
      {"solver", replace(kGood, R"("stack")", R"("plant": {"solver_iterations": 0.5}, "stack")"),
       "'plant.solver_iterations'"},
      {"seed", replace(kGood, R"("stack")", R"("plant": {"sensor": {"seed": 1e30}}, "stack")"), "'plant.sensor.seed'"},
      {"robot", replace(kGood, R"("stack")", R"("robot": "model", "stack")"), "'robot'"},
      // A long angle text used to overflow the stack in std::regex (SIGSEGV).
      {"long_angle", replace(kGood, R"("pi/6")", "\"" + std::string(200000, ' ') + "pi\""), "'q0[1]'"},
  };
  for (const Bad& b : bad) {
    try {
      (void)load_scenario(write_temp(b.name, b.text));
      ADD_FAILURE() << b.name << ": no error";
    } catch (const ScenarioError& e) {
      EXPECT_NE(std::string(e.what()).find(b.must_mention), std::string::npos) << b.name << ": " << e.what();
    }
  }
  EXPECT_THROW((void)load_scenario("/nonexistent/x.json"), ScenarioError);
}

TEST(Scenario, CommandLineExitsNonZeroOnBadInput) {
  const std::string exe = LWRCTL_SIM_EXE;
  auto exit_code = [&](const std::string& args) {
    const int rc = std::system((exe + " " + args + " > /dev/null 2>&1").c_str());
    EXPECT_TRUE(WIFEXITED(rc)) << args << ": crashed";  // not a signal
    return WEXITSTATUS(rc);
  };
  const auto bad = write_temp("cli_bad", replace(kGood, "[0, 10, 0]", "\"ten\""));
  EXPECT_EQ(exit_code("run " + bad.string() + " --no-plots --out /tmp/lwrctl_cli_test"), 3);
  EXPECT_EQ(exit_code("run /nonexistent/none.json"), 3);
  EXPECT_EQ(exit_code("frobnicate"), 2);
  EXPECT_EQ(exit_code("run case1 --duration abc"), 2);
  EXPECT_EQ(exit_code("run case1 --duration inf --no-plots --out /tmp/lwrctl_cli_test"), 2);
  EXPECT_EQ(exit_code("run case1 --duration 1e-9 --no-plots --out /tmp/lwrctl_cli_test"), 2);
  const auto fpe = write_temp("cli_fpe", replace(kGood, R"("stack")", R"("csv_every": 0.5, "duration": 0.01, "stack")"));
  EXPECT_EQ(exit_code("run " + fpe.string() + " --no-plots --out /tmp/lwrctl_cli_test"), 3);
  const auto deep = write_temp("cli_long_angle", replace(kGood, R"("pi/6")", "\"" + std::string(200000, '1') + "*pi\""));
  EXPECT_EQ(exit_code("run " + deep.string() + " --no-plots --out /tmp/lwrctl_cli_test"), 3);
  EXPECT_EQ(exit_code("--help"), 0);
  testing::internal::CaptureStderr();
  char arg0[] = "lwrctl-sim", arg1[] = "run";
  std::string path = bad.string();
  char* argv[] = {arg0, arg1, path.data()};
  EXPECT_EQ(cli_main(3, argv), 3);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("pushes[0].force"), std::string::npos) << err;
}

}  // namespace
}  // namespace lwrctl::sim
