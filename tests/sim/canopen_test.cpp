// The paper's cases through the CANopen transport (lwrctl-sim --transport canopen):
// the firmware behind the hal's JointDrives facade, the emulated CiA 402 drives and the
// force sensor on an in-process bus, bridged to the Bullet plant. Shortened scenarios
// as in cases_test.cpp, with the fine torque object (0x2071, 0.1 mN m) and with per
// mille (0x6071) for the offset it leaves; the bus log's COB-IDs; a drive fault ends the
// run "bus_fault".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/sim/canopen_transport.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "short_scenarios.hpp"

namespace lwrctl::sim {
namespace {

using nlohmann::json;

using test::shortened;

json run(const Scenario& s, const std::string& transport, const std::filesystem::path& out = {},
         std::optional<double> fault_at = std::nullopt, const std::string& torque_object = "fine") {
  RunOptions ro;
  ro.progress = false;
  ro.plots = false;
  ro.transport = transport;
  ro.torque_object = torque_object;
  ro.out_dir = out;
  ro.drive_fault_at = fault_at;
  return run_scenario(s, ro);
}

double window(const json& summary, std::size_t task, const char* w, const char* stat) {
  return summary["tasks"][task]["windows"][w][stat].get<double>();
}

// Tolerance of "comparable" (docs/results.md): the canopen run's RMS and max over the
// pushes and over their constant parts within 10 % of the direct run's, plus the
// quantization floor of the bus (0.02 mm, 0.05 N, 2e-5 for |eps|).
double floor_of(const json& task) {
  const std::string kind = task["kind"];
  if (kind == "force") return 0.05;
  if (kind == "orientation") return 2e-5;
  return 0.02e-3;
}

// Every case through the bus matches the direct run, over the pushes and over their
// constant parts (all.hold): the bus adds one cycle of transport delay and the torque
// quantization (0.1 mN m with the default fine torque object), which the loop takes
// (issue 8: the null-space gains are shaped for up to two cycles of delay; before that,
// Cases I and III went to their safe hold here). Case III joined with the fine object:
// per mille of the torque limit left its tip a 0.3 mm offset in all.hold (below).
class CanopenCases : public ::testing::TestWithParam<const char*> {};

TEST_P(CanopenCases, ThroughTheBusMatchesDirect) {
  const Scenario s = shortened(GetParam());
  const json d = run(s, "direct"), c = run(s, "canopen");
  EXPECT_EQ(c["transport"], "canopen");
  EXPECT_EQ(d["transport"], "direct");
  EXPECT_EQ(c["torque_object"], "fine");
  EXPECT_TRUE(d["torque_object"].is_null());
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  ASSERT_EQ(d["result"]["status"], "ok") << d["result"].dump();
  EXPECT_EQ(run_exit_code(c, true), kExitOk);
  EXPECT_TRUE(c["safety"]["events"].empty()) << c["safety"].dump();
  for (std::size_t i = 0; i < d["tasks"].size(); ++i) {
    const json& t = d["tasks"][i];
    for (const char* w : {"pushes", "all.hold"}) {
      for (const char* stat : {"rms", "max"}) {
        const double vd = window(d, i, w, stat), vc = window(c, i, w, stat);
        std::printf("  %s %s %s %s: direct %.4g, canopen %.4g\n", GetParam(),
                    t["label"].get<std::string>().c_str(), w, stat, vd, vc);
        EXPECT_NEAR(vc, vd, 0.1 * vd + floor_of(t)) << t["label"] << " " << w << " " << stat;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Paper, CanopenCases, ::testing::Values("case1", "case2", "case3"));

// The stated bounds of cases_test.cpp (docs/results.md): positions 0.2 mm, force
// 0.5 N, orientation |eps| 1e-3.
double bound(const json& task) {
  const std::string kind = task["kind"];
  if (kind == "force") return 0.5;
  if (kind == "orientation") return 1e-3;
  return 0.2e-3;
}

// The reason for the fine torque object: with the CiA 402 target torque 0x6071 in per
// mille of the joint's torque limit (0.176 N m steps on joints 1-2) Case III runs ok and
// the wrist matches the direct run, but the tool tip keeps an offset of about 0.3 mm
// during the constant pushes (direct: 0.003 mm). The observer, integrating the computed
// torque, takes the rounding for an external torque. It is the quantization, not the
// delay: the same run with the fine object (0.1 mN m), which has the same delay, holds
// the tip like the direct run, and so does the direct transport with up to 3 cycles of
// sensor delay (scripts/stability-margin).
TEST(CanopenTransport, PerMilleTorqueLeavesCaseIIIsTipAnOffsetTheFineObjectRemoves) {
  const Scenario s = shortened("case3");
  const json d = run(s, "direct"), pm = run(s, "canopen", {}, std::nullopt, "per-mille"),
             fine = run(s, "canopen");
  EXPECT_EQ(pm["torque_object"], "per-mille");
  for (const json* c : {&pm, &fine}) {
    ASSERT_EQ((*c)["result"]["status"], "ok") << (*c)["result"].dump();
    EXPECT_EQ(run_exit_code(*c, true), kExitOk);
    EXPECT_TRUE((*c)["safety"]["events"].empty()) << (*c)["safety"].dump();
  }
  ASSERT_EQ(d["result"]["status"], "ok") << d["result"].dump();
  const std::size_t tip = 0, wrist = 1;
  for (const char* stat : {"rms", "max"}) {
    const double vd = window(d, wrist, "pushes", stat), vc = window(pm, wrist, "pushes", stat);
    EXPECT_NEAR(vc, vd, 0.1 * vd + floor_of(d["tasks"][wrist])) << stat;
  }
  const double hold_d = window(d, tip, "all.hold", "max"),
               hold_pm = window(pm, tip, "all.hold", "max"),
               hold_fine = window(fine, tip, "all.hold", "max");
  std::printf("  case3 tip, constant pushes: max %.3g mm direct, %.3g mm per mille, %.3g mm fine\n",
              1e3 * hold_d, 1e3 * hold_pm, 1e3 * hold_fine);
  EXPECT_LT(hold_d, bound(d["tasks"][tip]));
  EXPECT_GT(hold_pm, 0.2e-3);  // the offset the per-mille object leaves (measured 0.33 mm) ...
  EXPECT_LT(hold_pm, 0.5e-3);
  EXPECT_GT(hold_pm, 10.0 * hold_fine);  // ... is gone with the fine one
  EXPECT_NEAR(hold_fine, hold_d, 0.1 * hold_d + floor_of(d["tasks"][tip]));
}

// A feedback PDO lost on the bus (joint 4's TPDO1 dropped for k cycles) reaches the
// firmware as stale data (Input::joints_fresh), never as NaN: the ladder of
// docs/controller.md "Stale data" - hold the torque 2 cycles, then the safe hold, beyond
// 20 cycles the latched fault, to which the transport reacts with a quick stop and ends
// the run as a bus fault.
TEST(CanopenTransport, LostFeedbackPdosFollowTheStaleDataLadder) {
  const Scenario base = shortened("case3");
  auto run_loss = [&](int cycles) {
    Scenario s = base;
    s.duration = 1.0;
    RunOptions ro;
    ro.progress = false;
    ro.plots = false;
    ro.transport = "canopen";
    ro.feedback_loss_at = 0.3;
    ro.feedback_loss_cycles = cycles;
    return run_scenario(s, ro);
  };
  auto cycles_of = [](const json& r, const char* event) -> long {
    const json& e = r["safety"]["events"];
    return e.contains(event) ? e[event]["cycles"].get<long>() : 0;
  };
  const json two = run_loss(2);
  EXPECT_EQ(two["result"]["status"], "ok") << two["result"].dump();
  EXPECT_EQ(cycles_of(two, "stale_data"), 2);
  EXPECT_EQ(cycles_of(two, "fault_latched"), 0);
  const json ten = run_loss(10);
  EXPECT_EQ(ten["result"]["status"], "safe_hold") << ten["result"].dump();
  EXPECT_TRUE(ten["result"]["complete"].get<bool>());
  EXPECT_EQ(cycles_of(ten, "stale_data"), 10);
  EXPECT_EQ(ten["result"]["safe_hold"]["cycles"].get<long>(), 8);  // cycles 3..10
  const json long_loss = run_loss(40);
  EXPECT_EQ(long_loss["result"]["status"], "bus_fault") << long_loss["result"].dump();
  EXPECT_NE(long_loss["result"]["bus_fault"]["what"].get<std::string>().find("latched a fault"),
            std::string::npos);
  EXPECT_EQ(run_exit_code(long_loss, false), kExitBus);
  EXPECT_EQ(cycles_of(long_loss, "stale_data"), 21);  // the 21st latches
}

// bus.log is bounded (CanopenOptions::max_log_bytes, kMaxBusLogBytes by default): whole
// candump lines up to the bound, the frames after it counted, the bus unaffected.
TEST(CanopenTransport, BusLogStopsAtItsBoundAndCountsTheRest) {
  for (const std::size_t bound : {std::size_t{4096}, kMaxBusLogBytes}) {
    CanopenOptions o;
    o.max_log_bytes = bound;
    CanopenBus bus(o);
    const Measurement m{};
    ASSERT_TRUE(bus.bring_up(m)) << bus.error();
    Measurement seen;
    Vec7 applied;
    for (int k = 0; k < 200; ++k) {
      ASSERT_TRUE(bus.sample(m, seen, applied)) << bus.error();
      ASSERT_TRUE(bus.write(Vec7::Zero())) << bus.error();
    }
    EXPECT_LE(bus.log().size(), bound);
    ASSERT_FALSE(bus.log().empty());
    EXPECT_EQ(bus.log().back(), '\n');  // whole lines
    if (bound == 4096) {
      EXPECT_GT(bus.log_lost(), 1000u);  // about 24 frames per cycle
    } else {
      EXPECT_EQ(bus.log_lost(), 0u);
    }
  }
}

TEST(CanopenTransport, BusLogHasTheExpectedCobIds) {
  Scenario s = load_scenario(scenario_path("case2"));
  s.duration = 0.05;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "lwrctl_canopen_log_test";
  std::filesystem::remove_all(dir);
  const json c = run(s, "canopen", dir);
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  std::ifstream in(dir / "bus.log");
  ASSERT_TRUE(in.good());
  // The default layout: two buses, joints 1-4 on can0, joints 5-7 and the sensor on can1
  // (docs/hal.md "Bus budget"); PDOs and SYNC as FD frames with bit rate switch.
  std::map<std::string, std::map<std::uint32_t, std::size_t>> on;
  std::size_t lines = 0, bad = 0, classic_pdos = 0;
  std::uint64_t last_t = 0;
  bool monotonic = true;
  for (std::string line; std::getline(in, line);) {
    ++lines;
    hal::can::Frame f{};
    std::string_view iface;
    if (hal::can::parse_candump(line, f, iface) != hal::Status::kOk ||
        (iface != "can0" && iface != "can1")) {
      ++bad;
      continue;
    }
    monotonic = monotonic && f.timestamp_ns >= last_t;
    last_t = f.timestamp_ns;
    ++on[std::string(iface)][f.id];
    const std::uint32_t fn = f.id & 0x780u;
    const bool pdo_or_sync = f.id == 0x080 || fn == 0x180 || fn == 0x200 || fn == 0x280;
    if (pdo_or_sync && !(f.fd() && f.brs())) ++classic_pdos;
  }
  EXPECT_EQ(bad, 0u);
  EXPECT_TRUE(monotonic);
  EXPECT_GT(lines, 100u);
  EXPECT_EQ(classic_pdos, 0u);
  EXPECT_GE(on["can0"][0x000], 4u);  // NMT: pre-operational, start (4 drives)
  EXPECT_GE(on["can1"][0x000], 4u);  // (3 drives + the sensor)
  const std::size_t steps = 50;
  EXPECT_GE(on["can0"][0x080], steps);  // one SYNC per cycle on each bus
  EXPECT_GE(on["can1"][0x080], steps);
  for (std::uint32_t n = 1; n <= 7; ++n) {
    auto& count = on[n <= 4 ? "can0" : "can1"];
    auto& other = on[n <= 4 ? "can1" : "can0"];
    EXPECT_GE(count[0x600 + n], 5u) << n;                // SDO requests (configuration)
    EXPECT_EQ(count[0x580 + n], count[0x600 + n]) << n;  // each answered
    EXPECT_GE(count[0x200 + n], steps) << n;             // RPDO1: controlword, target torque
    EXPECT_GE(count[0x180 + n], steps) << n;             // TPDO1
    EXPECT_GE(count[0x280 + n], steps) << n;             // TPDO2
    EXPECT_GE(count[0x700 + n], 1u) << n;                // heartbeat
    EXPECT_EQ(other[0x200 + n] + other[0x180 + n] + other[0x600 + n], 0u)
        << n;  // nothing on the other bus
  }
  auto& count = on["can1"];
  EXPECT_GE(count[0x608], 5u);     // the facade configures the sensor too
  EXPECT_GE(count[0x188], steps);  // force sensor
  EXPECT_GE(count[0x288], steps);
  EXPECT_EQ(on["can0"][0x081], 0u);  // no EMCY from a drive in a healthy run
  std::filesystem::remove_all(dir);
}

// The torque the closed loop puts on the plant (CSV tau, = ControllerReply::tau) is
// what the drives apply: a whole number of the torque object's steps (per mille of the
// joint's torque limit, or 0.1 mN m), zero in the first cycle.
class PlantTorque : public ::testing::TestWithParam<const char*> {};

TEST_P(PlantTorque, IsTheDrivesQuantizedTorque) {
  const std::string object = GetParam();
  Scenario s = load_scenario(scenario_path("case2"));
  s.duration = 0.1;
  s.csv_every = 1;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("lwrctl_canopen_tau_test_" + object);
  std::filesystem::remove_all(dir);
  const json c = run(s, "canopen", dir, std::nullopt, object);
  ASSERT_EQ(c["result"]["status"], "ok") << c["result"].dump();
  const Vec7 tau_max = model::nominal_params().tau_max;
  std::ifstream in(dir / "timeseries.csv");
  std::string line;
  ASSERT_TRUE(std::getline(in, line));  // header
  std::size_t rows = 0, nonzero = 0, off_per_mille_grid = 0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_GE(v.size(), 22u);
    for (int j = 0; j < 7; ++j) {
      const double tau = v[15 + static_cast<std::size_t>(j)];  // t, q1..7, qd1..7, tau1..7
      // The CSV's 7 significant digits hold 0.1 mN m exactly below 1000 N m.
      const double step = object == "fine" ? 1e-4 : tau_max[j] * 1e-3;
      const double steps = tau / step;
      EXPECT_NEAR(steps, std::round(steps), 1e-3) << "row " << rows << " joint " << j + 1;
      const double pm = tau / (tau_max[j] * 1e-3);
      off_per_mille_grid += std::abs(pm - std::round(pm)) > 1e-3 ? 1u : 0u;
      if (rows == 0) {
        EXPECT_EQ(tau, 0.0) << j + 1;  // the drives held zero while activating
      }
      nonzero += tau != 0.0 ? 1u : 0u;
    }
    ++rows;
  }
  EXPECT_EQ(rows, 100u);
  EXPECT_GT(nonzero, 100u);  // gravity torques on joints 2 and 4 at least
  if (object == "fine") {
    EXPECT_GT(off_per_mille_grid, 100u);  // finer than per mille, visibly
  } else {
    EXPECT_EQ(off_per_mille_grid, 0u);
  }
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(TorqueObjects, PlantTorque, ::testing::Values("fine", "per-mille"),
                         [](const ::testing::TestParamInfo<const char*>& i) {
                           return std::string(i.param) == "fine" ? "fine_0x2071"
                                                                 : "per_mille_0x6071";
                         });

// --torque-object: checked before any run, and only with a transport that has drives.
TEST(CanopenTransport, TorqueObjectOptionOnTheCommandLine) {
  auto code = [](std::vector<std::string> args) {
    std::vector<char*> argv;
    static char name[] = "lwrctl-sim";
    argv.push_back(name);
    for (std::string& a : args) argv.push_back(a.data());
    testing::internal::CaptureStderr();
    const int rc = cli_main(static_cast<int>(argv.size()), argv.data());
    const std::string err = testing::internal::GetCapturedStderr();
    return std::make_pair(rc, err);
  };
  auto [rc, err] = code({"run", "case2", "--transport", "canopen", "--torque-object", "mnm"});
  EXPECT_EQ(rc, kExitUsage);
  EXPECT_NE(err.find("expected fine or per-mille"), std::string::npos) << err;
  std::tie(rc, err) = code({"run", "case2", "--torque-object", "fine"});  // direct: no drives
  EXPECT_EQ(rc, kExitUsage);
  EXPECT_NE(err.find("needs --transport canopen"), std::string::npos) << err;
  std::tie(rc, err) = code({"demo", "--transport", "direct", "--torque-object", "per-mille"});
  EXPECT_EQ(rc, kExitUsage);
  std::tie(rc, err) = code({"run", "case2", "--transport", "canopen", "--torque-object"});
  EXPECT_EQ(rc, kExitUsage);
  EXPECT_NE(err.find("needs a value"), std::string::npos) << err;
}

TEST(CanopenTransport, DriveFaultIsAReportedBusFaultNotACrash) {
  Scenario s = load_scenario(scenario_path("case2"));
  s.duration = 0.2;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "lwrctl_canopen_fault_test";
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
  EXPECT_NE(r.table.find("| case | observer | task | interval | RMS error direct | canopen |"),
            std::string::npos);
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
