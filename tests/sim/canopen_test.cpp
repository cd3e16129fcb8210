// The paper's cases through the CANopen transport (lwrctl-sim --transport canopen):
// the firmware behind the hal's JointDrives facade, the emulated CiA 402 drives and the
// force sensor on an in-process bus, bridged to the Bullet plant. Shortened scenarios
// as in cases_test.cpp; the bus log's COB-IDs; a drive fault ends the run "bus_fault".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <vector>
#include <string>

#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "short_scenarios.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;

using test::shortened;

json run(const Scenario& s, const std::string& transport, const std::filesystem::path& out = {},
         std::optional<double> fault_at = std::nullopt) {
  RunOptions ro;
  ro.progress = false;
  ro.plots = false;
  ro.transport = transport;
  ro.out_dir = out;
  ro.drive_fault_at = fault_at;
  return run_scenario(s, ro);
}

double window(const json& summary, std::size_t task, const char* w, const char* stat) {
  return summary["tasks"][task]["windows"][w][stat].get<double>();
}

// Tolerance of "comparable" (docs/results.md): the canopen run's RMS and max over the
// pushes within 10 % of the direct run's, plus the quantization floor of the bus (0.02
// mm, 0.05 N, 2e-5 for |eps|).
double floor_of(const json& task) {
  const std::string kind = task["kind"];
  if (kind == "force") return 0.05;
  if (kind == "orientation") return 2e-5;
  return 0.02e-3;
}

// Every case through the bus matches the direct run: the bus adds one cycle of transport
// delay and the torque quantization (per mille of the rated torque), which the loop
// takes (issue 8: the null-space gains are shaped for up to two cycles of delay; before
// that, Cases I and III went to their safe hold here).
class CanopenCases : public ::testing::TestWithParam<const char*> {};

TEST_P(CanopenCases, ThroughTheBusMatchesDirect) {
  const Scenario s = shortened(GetParam());
  const json d = run(s, "direct"), c = run(s, "canopen");
  EXPECT_EQ(c["transport"], "canopen");
  EXPECT_EQ(d["transport"], "direct");
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  ASSERT_EQ(d["result"]["status"], "ok") << d["result"].dump();
  EXPECT_EQ(run_exit_code(c, true), kExitOk);
  for (std::size_t i = 0; i < d["tasks"].size(); ++i) {
    const json& t = d["tasks"][i];
    for (const char* stat : {"rms", "max"}) {
      const double vd = window(d, i, "pushes", stat), vc = window(c, i, "pushes", stat);
      std::printf("  %s %s %s: direct %.4g, canopen %.4g\n", GetParam(),
                  t["label"].get<std::string>().c_str(), stat, vd, vc);
      EXPECT_NEAR(vc, vd, 0.1 * vd + floor_of(t)) << t["label"] << " " << stat;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Paper, CanopenCases, ::testing::Values("case1", "case2"));

// The stated bounds of cases_test.cpp (docs/results.md): positions 0.2 mm, force
// 0.5 N, orientation |eps| 1e-3.
double bound(const json& task) {
  const std::string kind = task["kind"];
  if (kind == "force") return 0.5;
  if (kind == "orientation") return 1e-3;
  return 0.2e-3;
}

// Case III through the bus runs without a safe hold or fallback now (it used to reach
// the safe hold 0.2 s after the first push), and the wrist matches the direct run. The
// tool tip keeps an offset of about 0.3 mm during the constant pushes (direct: 0.003
// mm): the torque reaches the drives in per mille of the joint's torque limit (0.18 N m
// on joints 1-2), and the tip task is the stiffest; the direct transport with up to 3
// cycles of delay shows no such offset (scripts/stability-margin), so it is the
// quantization, not the delay (the torque-quantization study is open in issue 9).
TEST(CanopenTransport, CaseIIIRunsThroughTheBusWithTheTipOffsetOfTheTorqueQuantization) {
  const Scenario s = shortened("case3");
  const json d = run(s, "direct"), c = run(s, "canopen");
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  ASSERT_EQ(d["result"]["status"], "ok") << d["result"].dump();
  EXPECT_EQ(run_exit_code(c, true), kExitOk);
  EXPECT_TRUE(c["safety"]["events"].empty()) << c["safety"].dump();
  const std::size_t tip = 0, wrist = 1;
  for (const char* stat : {"rms", "max"}) {
    const double vd = window(d, wrist, "pushes", stat), vc = window(c, wrist, "pushes", stat);
    EXPECT_NEAR(vc, vd, 0.1 * vd + floor_of(d["tasks"][wrist])) << stat;
  }
  const double hold_d = window(d, tip, "all.hold", "max"),
               hold_c = window(c, tip, "all.hold", "max");
  std::printf("  case3 tip, constant pushes: max %.3g mm direct, %.3g mm through the bus\n",
              1e3 * hold_d, 1e3 * hold_c);
  EXPECT_LT(hold_d, bound(d["tasks"][tip]));
  EXPECT_LT(hold_c, 0.5e-3);
}

TEST(CanopenTransport, BusLogHasTheExpectedCobIds) {
  Scenario s = load_scenario(scenario_path("case2"));
  s.duration = 0.05;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "lwrctl_canopen_log_test";
  std::filesystem::remove_all(dir);
  const json c = run(s, "canopen", dir);
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  std::ifstream in(dir / "bus.log");
  ASSERT_TRUE(in.good());
  std::map<std::uint32_t, std::size_t> count;
  std::size_t lines = 0, bad = 0;
  std::uint64_t last_t = 0;
  bool monotonic = true;
  for (std::string line; std::getline(in, line);) {
    ++lines;
    hal::can::Frame f{};
    std::string_view iface;
    if (hal::can::parse_candump(line, f, iface) != hal::Status::kOk || iface != "can0") {
      ++bad;
      continue;
    }
    monotonic = monotonic && f.timestamp_ns >= last_t;
    last_t = f.timestamp_ns;
    ++count[f.id];
  }
  EXPECT_EQ(bad, 0u);
  EXPECT_TRUE(monotonic);
  EXPECT_GT(lines, 100u);
  EXPECT_GE(count[0x000], 8u);  // NMT: pre-operational, start (7 drives + the sensor)
  const std::size_t steps = 50;
  EXPECT_GE(count[0x080], steps);  // one SYNC per cycle
  for (std::uint32_t n = 1; n <= 7; ++n) {
    EXPECT_GE(count[0x600 + n], 5u) << n;     // SDO requests (configuration)
    EXPECT_EQ(count[0x580 + n], count[0x600 + n]) << n;  // each answered
    EXPECT_GE(count[0x200 + n], steps) << n;  // RPDO1: controlword, target torque
    EXPECT_GE(count[0x180 + n], steps) << n;  // TPDO1
    EXPECT_GE(count[0x280 + n], steps) << n;  // TPDO2
    EXPECT_GE(count[0x700 + n], 1u) << n;     // heartbeat
  }
  EXPECT_GE(count[0x188], steps);  // force sensor
  EXPECT_GE(count[0x288], steps);
  EXPECT_EQ(count[0x081], 0u);  // no EMCY from a drive in a healthy run
  std::filesystem::remove_all(dir);
}

// The torque the closed loop puts on the plant (CSV tau, = ControllerReply::tau) is
// what the drives apply: per mille of the joint's torque limit, zero in the first cycle.
TEST(CanopenTransport, PlantTorqueIsTheDrivesQuantizedTorque) {
  Scenario s = load_scenario(scenario_path("case2"));
  s.duration = 0.1;
  s.csv_every = 1;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "lwrctl_canopen_tau_test";
  std::filesystem::remove_all(dir);
  const json c = run(s, "canopen", dir);
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  const Vec7 tau_max = model::nominal_params().tau_max;
  std::ifstream in(dir / "timeseries.csv");
  std::string line;
  ASSERT_TRUE(std::getline(in, line));  // header
  std::size_t rows = 0, nonzero = 0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_GE(v.size(), 22u);
    for (int j = 0; j < 7; ++j) {
      const double tau = v[15 + static_cast<std::size_t>(j)];  // t, q1..7, qd1..7, tau1..7
      const double steps = tau / (tau_max[j] * 1e-3);
      EXPECT_NEAR(steps, std::round(steps), 1e-3) << "row " << rows << " joint " << j + 1;
      if (rows == 0) {
        EXPECT_EQ(tau, 0.0) << j + 1;  // the drives held zero while activating
      }
      nonzero += tau != 0.0 ? 1u : 0u;
    }
    ++rows;
  }
  EXPECT_EQ(rows, 100u);
  EXPECT_GT(nonzero, 100u);  // gravity torques on joints 2 and 4 at least
  std::filesystem::remove_all(dir);
}

TEST(CanopenTransport, DriveFaultIsAReportedBusFaultNotACrash) {
  Scenario s = load_scenario(scenario_path("case2"));
  s.duration = 0.2;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "lwrctl_canopen_fault_test";
  std::filesystem::remove_all(dir);
  const json c = run(s, "canopen", dir, 0.05);
  const json& r = c["result"];
  EXPECT_EQ(r["status"], "bus_fault") << r.dump();
  EXPECT_FALSE(r["complete"].get<bool>());
  ASSERT_TRUE(r["bus_fault"].is_object()) << r.dump();
  const std::string what = r["bus_fault"]["what"];
  EXPECT_NE(what.find("drive fault"), std::string::npos) << what;
  EXPECT_NE(what.find("joint 4"), std::string::npos) << what;
  EXPECT_NE(what.find("0x4310"), std::string::npos) << what;  // the EMCY the facade saw
  const double t = r["bus_fault"]["t"].get<double>();
  EXPECT_GE(t, 0.05);
  EXPECT_LT(t, 0.06);  // detected within a few cycles
  EXPECT_LT(r["steps"].get<long>(), r["steps_planned"].get<long>());
  EXPECT_EQ(run_exit_code(c, false), kExitBus);
  EXPECT_TRUE(std::filesystem::exists(dir / "bus.log"));
  EXPECT_TRUE(std::filesystem::exists(dir / "summary.json"));
  std::filesystem::remove_all(dir);
}

TEST(CanopenTransport, DemoWithBothTransportsAddsTheSideBySideTable) {
  DemoOptions d;
  d.out_dir = std::filesystem::temp_directory_path() / "lwrctl_canopen_demo_test";
  std::filesystem::remove_all(d.out_dir);
  d.cases = {"case2"};
  d.plots = false;
  d.duration = 0.2;
  d.transports = {"direct", "canopen"};
  const DemoResult r = run_demo(d);
  ASSERT_EQ(r.runs.size(), 4u);
  EXPECT_NE(r.table.find("| case | task | interval | RMS error with observer"), std::string::npos);
  EXPECT_NE(r.table.find("| case | observer | task | interval | RMS error direct | canopen |"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(d.out_dir / "case2_obs" / "summary.json"));
  EXPECT_FALSE(std::filesystem::exists(d.out_dir / "case2_obs" / "bus.log"));
  EXPECT_TRUE(std::filesystem::exists(d.out_dir / "case2_noobs_canopen" / "bus.log"));
  // The direct-only demo table is the first part, unchanged.
  DemoOptions one = d;
  one.transports = {"direct"};
  const DemoResult r1 = run_demo(one);
  EXPECT_EQ(r.table.substr(0, r1.table.size()), r1.table);
  EXPECT_EQ(r1.table.find("RMS error direct"), std::string::npos);
  std::filesystem::remove_all(d.out_dir);
}

}  // namespace
}  // namespace lwrctl::sim
