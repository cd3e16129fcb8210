// The command line of lwrctl-sim.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <sstream>
#include <vector>

#include "lwrctl/sim/collision_study.hpp"
#include "lwrctl/sim/robustness_study.hpp"
#include "lwrctl/sim/runner.hpp"
#include "output.hpp"
#ifdef LWRCTL_HAVE_SOCKETCAN
#include "socketcan_nodes.hpp"
#endif

namespace lwrctl::sim {
namespace {

using nlohmann::json;

constexpr const char* kUsage = R"(lwrctl-sim: the paper's case studies on a Bullet plant

usage:
  lwrctl-sim run NAME|FILE [--no-observer] [--out DIR] [--duration S] [--no-plots] [--check]
                           [--transport direct|canopen] [--torque-object fine|per-mille]
                           [--bus-layout two-fd|one-fd|one-classic]
                           [--drive-fault-at S] [--max-steps N] [--max-csv-bytes N]
                           [--mcap] [--no-replay]
  lwrctl-sim run --scenario FILE [...]
  lwrctl-sim demo [--out DIR] [--duration S] [--no-plots] [--cases case1,case2,case3] [--check]
                  [--transport direct|canopen|both] [--torque-object fine|per-mille]
                  [--max-steps N] [--max-csv-bytes N] [--mcap] [--no-replay]
  lwrctl-sim plant --can IFACE[,IFACE2] NAME|FILE [--duration S] [--out DIR] [--no-plots]
                   [--bus-layout two-fd|one-fd|one-classic] [--rt-priority N]
                   [--startup-timeout S] [--sync-timeout S] [--mcap] [--no-replay]
  lwrctl-sim collisions [--count N] [--pushes N] [--seed S | --seeds A..B|A,B,..]
                        [--tuning-seeds A,B|none] [--jobs J] [--window S] [--no-false-alarms]
                        [--sensor-noise] [--q-noise R] [--qd-noise R] [--encoder-counts N]
                        [--sensor-delay D] [--mass-error F] [--friction]
                        [--out DIR] [--trace-index I]
  lwrctl-sim collisions --trace FILE.json --out DIR
  lwrctl-sim robustness [--count N] [--seed S] [--jobs J] [--duration S] [--worst K]
                        [--out DIR]
  lwrctl-sim --help

run    one scenario (NAME = case1, case2, case3 from sim_host/scenarios/, or a JSON
       file). Writes DIR/timeseries.csv, DIR/summary.json and DIR/*.png
       (default DIR: out/NAME_obs or out/NAME_noobs). --no-observer switches the
       observer compensation off (the observer still estimates, for the plots).
plant  the plant side of the two-process loop (issue 10, docs/vcan.md): the Bullet plant
       with the emulated drives and the force sensor on SocketCAN (--can, one
       interface per bus of --bus-layout; default two-fd: --can vcan0,vcan2), one
       physics step per SYNC of the controller (lwrctl-ctrl on the same interfaces).
       Writes the run's outputs like run (ground truth, task errors), bus.log of what
       the nodes received and sent; default DIR out/NAME_plant. Exit 7 when the
       controller stops sending SYNC or disables the drives before the end; exit 10
       when no controller configured and enabled the drives within --startup-timeout S
       (default 20), exit 7 too when no SYNC came for --sync-timeout S (default 1; the
       aarch64 board program under qemu-user needs more for its first cycle).
       --rt-priority N: SCHED_FIFO at N while serving the bus (when permitted).
demo   all cases with and without the observer; prints the comparison table
       (case, task, interval, error with observer, error without, ratio) and
       writes DIR/table.md (default DIR: out/demo).
collisions  the randomized impact study of docs/collisions.md: N seeded real impacts
       (default 200) during Cases I-III, each with the reflex and without reaction,
       --pushes N pushing bodies (default 60) each with the reflex, the stop and
       without reaction, then the false-alarm runs; prints the table, writes
       DIR/study.json and
       DIR/table.md (default DIR: out/collisions). --seeds A..B: the study on each
       seed, every figure per seed with min / median / max over the seeds not in
       --tuning-seeds (default 1: the levels were tuned on it; marked, left out),
       pooled over them, and the issue-19 targets per seed (DIR/seed_S.md each);
       --jobs J runs in parallel. --sensor-noise: the plant's sensors with q noise
       1e-4 rad, qd noise 1e-2 rad/s, 2^16 counts per revolution, 1 cycle delay
       (or --q-noise, --qd-noise, --encoder-counts, --sensor-delay), stated to the
       controller, whose levels rise by that noise; --mass-error F: the impact and
       push runs' masses x (1 +- F), --friction: with friction. --trace FILE.json: one impact
       scenario traced every cycle into DIR/trace.csv (sim_host/plot/plot_collision.py).
robustness  the randomized robustness study of docs/results.md (issue 18): N runs
       (default 60) cycling through Cases I-III with and without the observer, each
       under conditions drawn with --seed S from the design region (sensor noise,
       quantization, one-sample glitches of q and qd, delay, force noise and bias,
       link masses 0.6-1.5x, friction, pushes of 5-40 N on random links), each with
       its nominal twin; --jobs J runs in parallel (default 1); --duration S per run
       (default 6); prints one table, writes DIR/robustness.json, DIR/table.md and the
       --worst K runs (default 5) as scenario files that reproduce them (default DIR:
       out/robustness). Exit 0 when every run was made, whatever they showed.

--transport T    direct (default of run): the controller's torque goes straight into the
                 plant; canopen: through the CANopen bus (JointDrives facade, emulated
                 CiA 402 drives and force sensor, SYNC/PDO lock-step, one cycle of
                 transport delay, torque quantized by --torque-object);
                 writes DIR/bus.log (candump -l format). Default DIR gets "_canopen"
                 ("_canopen_per_mille" with --torque-object per-mille).
                 demo: both (its default) runs every case through both and adds a
                 table with the two side by side (docs/results.md).
--torque-object O  canopen: the drives' target / actual torque objects. fine (default):
                 0x2071 / 0x2077, manufacturer-specific INTEGER32 in 0.1 mN m;
                 per-mille: 0x6071 / 0x6077 of CiA 402, per mille of the joint's torque
                 limit (0.176 / 0.100 / 0.038 N m steps; leaves the tool tip an offset of
                 about 0.3 mm during constant pushes, docs/results.md).
--bus-layout L   canopen: two-fd (default): joints 1-4 on can0, joints 5-7 and the force
                 sensor on can1, PDOs and SYNC as CAN FD frames with bit rate switch (the
                 layout that fits 1 ms under 70 % load at 1 / 5 Mbit/s); one-fd / one-classic:
                 every node on can0 (docs/hal.md "Bus budget").
--drive-fault-at S  canopen only: the drive of joint 4 raises an over-temperature
                 fault at t = S (tests the fault path: exit 7, result "bus_fault").
--mcap           also write DIR/run.mcap (joint states, DH frames as transforms, forces,
                 residual, mode, collision events; JSON channels for Foxglove / Lichtblick)
--no-replay      no DIR/replay.html (written by default: open it in a browser, offline)
--check          exit 6 if a run hit the controller's safe hold or the section 5.4
                 fallback (they are reported in any case: summary.json "result",
                 marked in the table).
--max-steps N    at most N control cycles per run (default 1000000, i.e. 1000 s at
                 dt = 1 ms); checked before the run starts.
--max-csv-bytes N  at most N bytes per timeseries.csv (default 268435456 = 256 MiB);
                 checked before the run starts against rows x the longest row.

A run whose plant state, ground truth or controller output becomes non-finite stops
at that cycle; summary.json says where (result.non_finite). Windows without samples
(e.g. an interval after the end of a shortened run) are null / "no data", never 0.

exit codes:
  0  every requested output written completely, all reported numbers finite
     (with --check also: no safe hold and no fallback)
  1  internal error (a bug)
  2  bad command line (unknown option, bad value; a limit exceeded by --duration)
  3  invalid scenario: the message names the file, the field and the accepted range
     (also a scenario the controller rejects, or one over --max-steps/--max-csv-bytes)
  4  an output could not be written completely (folder, CSV, summary.json, table.md,
     plots; the CSV would pass --max-csv-bytes)
  5  a run produced a non-finite value (stopped there; see summary.json)
  6  --check: a run hit the safe hold or the fallback
  7  --transport canopen: the bus failed during the run (e.g. a drive fault; stopped
     there, summary.json result.bus_fault says where and why)
  8  the plant left the physics it models: a joint at Bullet's velocity clamp or beyond
     its limits (stopped there, summary.json result.plant_limit says where and which)
  10 plant: no controller configured and enabled the drives within --startup-timeout
     (9 is lwrctl-ctrl's "interrupted"; lwrctl-ctrl exits 10 when the drives do not
     come up)
)";

// Seeds: "A..B" (inclusive) or "A,B,C".
std::vector<std::uint64_t> parse_seed_list(const char* opt, const std::string& v) {
  std::vector<std::uint64_t> out;
  const auto dots = v.find("..");
  if (dots != std::string::npos) {
    const auto a = parse_count(opt, v.substr(0, dots), 0, 1ull << 53);
    const auto b = parse_count(opt, v.substr(dots + 2), a, std::min(1ull << 53, a + 999));
    for (auto s = a; s <= b; ++s) out.push_back(s);
    return out;
  }
  std::size_t start = 0;
  while (start <= v.size()) {
    const auto comma = v.find(',', start);
    const std::string part =
        v.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    out.push_back(parse_count(opt, part, 0, 1ull << 53));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (out.size() > 1000) throw std::invalid_argument(std::string(opt) + ": at most 1000 seeds");
  return out;
}

// A duration option's value: a finite number of seconds > 0.
double parse_duration(const char* opt, const std::string& v) {
  return parse_number(opt, v, 0.0, std::numeric_limits<double>::max(), true, "s");
}

void print_run(const Scenario& sc, const RunOptions& ro, const json& s) {
  const json& r = s["result"];
  const std::string status = r["status"];
  const std::string where = (ro.out_dir / "summary.json").string();
  if (status == "non_finite") {
    std::cout << sc.name << " (" << ro.tag
              << ") STOPPED at t = " << r["non_finite"]["t"].get<double>() << " s: non-finite "
              << r["non_finite"]["what"].get<std::string>() << " (" << where << ")\n";
  } else if (status == "bus_fault" || status == "plant_limit") {
    std::cout << sc.name << " (" << ro.tag << ", " << ro.transport
              << ") STOPPED at t = " << r[status]["t"].get<double>() << " s: "
              << (status == "plant_limit" ? "the plant left its physics: " : "")
              << r[status]["what"].get<std::string>() << " (" << where << ")\n";
  } else {
    std::cout << sc.name << " (" << ro.tag << ") done in " << s["wall_time_s"].get<double>()
              << " s: " << where << "\n";
  }
  if (s.contains("replay"))
    for (const char* k : {"html", "mcap"})
      if (s["replay"].contains(k) && s["replay"][k].is_string())
        std::cout << "  " << (std::string(k) == "html" ? "replay: " : "mcap: ")
                  << s["replay"][k].get<std::string>() << "\n";
  for (const json& t : s["tasks"]) {
    const std::string unit = t["unit"];
    auto f = [&](const json& v) { return format_task_value(v, unit); };
    std::cout << "  " << t["label"].get<std::string>() << ": RMS " << f(t["windows"]["all"]["rms"])
              << ", max " << f(t["windows"]["all"]["max"]) << "\n";
  }
  for (const char* k : {"safe_hold", "fallback"})
    if (!r[k].is_null())
      std::cout << "  " << (std::string(k) == "safe_hold" ? "SAFE HOLD" : "FALLBACK (section 5.4)")
                << " from t = " << r[k]["first_time"].get<double>() << " s, "
                << r[k]["cycles"].get<long>() << " cycles\n";
}

// The worse of two exit codes of runs (non-finite before --check).
int worse(int a, int b) {
  for (int c : {kExitBus, kExitPlantLimit, kExitNonFinite, kExitCheck})
    if (a == c || b == c) return c;
  return kExitOk;
}

}  // namespace

int cli_main(int argc, char** argv) {
  std::vector<std::string> a(argv + 1, argv + argc);
  if (a.empty() || a[0] == "--help" || a[0] == "-h" || a[0] == "help") {
    std::cout << kUsage;
    return a.empty() ? kExitUsage : kExitOk;
  }
  try {
    const std::string cmd = a[0];
    if (cmd == "collisions") {
      StudyOptions so;
      std::optional<std::string> trace, cout_dir;
      for (std::size_t i = 1; i < a.size(); ++i) {
        auto value = [&](const char* opt) {
          if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
          return a[++i];
        };
        if (a[i] == "--count") so.count = static_cast<int>(parse_count("--count", value("--count"), 0, 100000));
        else if (a[i] == "--seed") so.seed = parse_count("--seed", value("--seed"), 0, 1ull << 53);
        else if (a[i] == "--seeds")
          so.seeds = parse_seed_list("--seeds", value("--seeds"));
        else if (a[i] == "--tuning-seeds") {
          const std::string v = value("--tuning-seeds");
          so.tuning_seeds =
              v == "none" ? std::vector<std::uint64_t>{} : parse_seed_list("--tuning-seeds", v);
        } else if (a[i] == "--jobs")
          so.jobs = static_cast<int>(parse_count("--jobs", value("--jobs"), 1, 64));
        else if (a[i] == "--sensor-noise") {
          // The robustness study's sensors (issue 18): q 1e-4 rad, qd 1e-2 rad/s, 2^16
          // counts per revolution, one cycle of delay.
          so.q_noise = 1e-4;
          so.qd_noise = 1e-2;
          so.encoder_counts_per_rev = 65536;
          so.sensor_delay = 1;
        } else if (a[i] == "--q-noise")
          so.q_noise = parse_number("--q-noise", value("--q-noise"), 0, 0.01, false, "rad");
        else if (a[i] == "--qd-noise")
          so.qd_noise = parse_number("--qd-noise", value("--qd-noise"), 0, 1, false, "rad/s");
        else if (a[i] == "--encoder-counts")
          so.encoder_counts_per_rev = static_cast<double>(
              parse_count("--encoder-counts", value("--encoder-counts"), 0, 1000000000));
        else if (a[i] == "--sensor-delay")
          so.sensor_delay =
              static_cast<int>(parse_count("--sensor-delay", value("--sensor-delay"), 0, 5));
        else if (a[i] == "--mass-error")
          so.mass_error = parse_number("--mass-error", value("--mass-error"), 0, 0.5);
        else if (a[i] == "--friction")
          so.friction = true;
        else if (a[i] == "--window") so.window = parse_duration("--window", value("--window"));
        else if (a[i] == "--case-duration") so.case_duration = parse_duration("--case-duration", value("--case-duration"));
        else if (a[i] == "--no-false-alarms") so.false_alarms = false;
        else if (a[i] == "--pushes") so.pushes = static_cast<int>(parse_count("--pushes", value("--pushes"), 0, 100000));
        else if (a[i] == "--out") cout_dir = value("--out");
        else if (a[i] == "--trace") trace = value("--trace");
        else if (a[i] == "--trace-index")
          so.trace_index = static_cast<int>(parse_count("--trace-index", value("--trace-index"), 0, 100000));
        else throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
      }
      const std::filesystem::path dir = cout_dir ? *cout_dir : "out/collisions";
      if (trace) {
        make_output_dir(dir);
        const json f = trace_impact_scenario(scenario_path(*trace), dir / "trace.csv");
        std::cout << f.dump(1) << "\n" << (dir / "trace.csv").string() << "\n";
        return kExitOk;
      }
      so.out_dir = dir;
      const StudyResult r = run_collision_study(so);
      std::cout << r.table;
      return kExitOk;
    }
    if (cmd == "robustness") {
      RobustnessOptions ro;
      std::optional<std::string> rout;
      for (std::size_t i = 1; i < a.size(); ++i) {
        auto value = [&](const char* opt) {
          if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
          return a[++i];
        };
        if (a[i] == "--count") ro.count = static_cast<int>(parse_count("--count", value("--count"), 1, 100000));
        else if (a[i] == "--seed") ro.seed = parse_count("--seed", value("--seed"), 0, 1ull << 53);
        else if (a[i] == "--jobs") ro.jobs = static_cast<int>(parse_count("--jobs", value("--jobs"), 1, 64));
        else if (a[i] == "--worst") ro.worst = static_cast<int>(parse_count("--worst", value("--worst"), 0, 1000));
        else if (a[i] == "--duration") ro.duration = parse_duration("--duration", value("--duration"));
        else if (a[i] == "--out") rout = value("--out");
        else throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
      }
      ro.out_dir = rout ? *rout : "out/robustness";
      const RobustnessResult r = run_robustness_study(ro);
      std::cout << r.table;
      return kExitOk;
    }
    std::optional<std::string> scenario, out;
    std::optional<double> duration, drive_fault_at;
    std::string transport = cmd == "demo" ? "both" : "direct";
    std::optional<std::string> torque_object, bus_layout, can_list;
    bool observer = true, plots = true, check = false;
    bool mcap = false, replay = true;  // issue 22
    int rt_priority = 0;
    std::optional<double> startup_timeout, sync_timeout;
    RunLimits limits;
    std::vector<std::string> cases = {"case1", "case2", "case3"};
    for (std::size_t i = 1; i < a.size(); ++i) {
      auto value = [&](const char* opt) {
        if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt) + " needs a value");
        return a[++i];
      };
      if (a[i] == "--help" || a[i] == "-h") {
        std::cout << kUsage;
        return kExitOk;
      } else if (a[i] == "--no-observer" && cmd == "run") {
        observer = false;
      } else if (a[i] == "--transport" && (cmd == "run" || cmd == "demo")) {
        transport = value("--transport");
        if (transport != "direct" && transport != "canopen" && (transport != "both" || cmd != "demo"))
          throw std::invalid_argument(cmd == "run" ? "--transport: expected direct or canopen"
                                                   : "--transport: expected direct, canopen or both");
      } else if (a[i] == "--torque-object" && (cmd == "run" || cmd == "demo")) {
        torque_object = value("--torque-object");
        if (*torque_object != "fine" && *torque_object != "per-mille")
          throw std::invalid_argument("--torque-object: expected fine or per-mille, got '" +
                                      torque_object->substr(0, 40) + "'");
      } else if (a[i] == "--can" && cmd == "plant") {
        can_list = value("--can");
      } else if (a[i] == "--startup-timeout" && cmd == "plant") {
        startup_timeout = parse_duration("--startup-timeout", value("--startup-timeout"));
      } else if (a[i] == "--sync-timeout" && cmd == "plant") {
        sync_timeout = parse_duration("--sync-timeout", value("--sync-timeout"));
      } else if (a[i] == "--rt-priority" && cmd == "plant") {
        rt_priority = static_cast<int>(parse_count("--rt-priority", value("--rt-priority"), 1, 99));
      } else if (a[i] == "--bus-layout" && (cmd == "run" || cmd == "plant")) {
        bus_layout = value("--bus-layout");
        if (*bus_layout != "two-fd" && *bus_layout != "one-fd" && *bus_layout != "one-classic")
          throw std::invalid_argument("--bus-layout: expected two-fd, one-fd or one-classic, got '" +
                                      bus_layout->substr(0, 40) + "'");
      } else if (a[i] == "--drive-fault-at" && cmd == "run") {
        drive_fault_at = parse_duration("--drive-fault-at", value("--drive-fault-at"));
      } else if (a[i] == "--mcap") {
        mcap = true;
      } else if (a[i] == "--no-replay") {
        replay = false;
      } else if (a[i] == "--no-plots") {
        plots = false;
      } else if (a[i] == "--check") {
        check = true;
      } else if (a[i] == "--out") {
        out = value("--out");
        if (out->empty()) throw std::invalid_argument("--out: expected a folder");
      } else if (a[i] == "--scenario" && (cmd == "run" || cmd == "plant")) {
        if (scenario) throw std::invalid_argument("run: one scenario only (see --help)");
        scenario = value("--scenario");
      } else if (a[i] == "--duration") {
        duration = parse_duration("--duration", value("--duration"));
      } else if (a[i] == "--max-steps") {
        limits.max_steps = static_cast<long long>(
            parse_count("--max-steps", value("--max-steps"), 1, 1000000000000ull));
      } else if (a[i] == "--max-csv-bytes") {
        limits.max_csv_bytes =
            parse_count("--max-csv-bytes", value("--max-csv-bytes"), 1, 1ull << 50);
      } else if (a[i] == "--cases" && cmd == "demo") {
        cases.clear();
        std::stringstream ss(value("--cases"));
        for (std::string c; std::getline(ss, c, ',');)
          if (!c.empty()) cases.push_back(c);
        if (cases.empty()) throw std::invalid_argument("--cases: expected a list like case1,case3");
      } else if ((cmd == "run" || cmd == "plant") && !scenario && a[i].rfind("--", 0) != 0) {
        scenario = a[i];
      } else {
        throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
      }
    }
    if (cmd == "run") {
      if (!scenario) throw std::invalid_argument("run: which scenario? (see --help)");
      const Scenario sc = load_scenario(scenario_path(*scenario));
      RunOptions ro;
      ro.observer = observer;
      ro.plots = plots;
      ro.duration = duration;
      ro.limits = limits;
      if (drive_fault_at && transport != "canopen")
        throw std::invalid_argument("--drive-fault-at needs --transport canopen");
      if (torque_object && transport != "canopen")
        throw std::invalid_argument("--torque-object needs --transport canopen");
      ro.transport = transport;
      if (torque_object) ro.torque_object = *torque_object;
      if (bus_layout && transport != "canopen")
        throw std::invalid_argument("--bus-layout needs --transport canopen");
      if (bus_layout) ro.bus_layout = *bus_layout;
      ro.drive_fault_at = drive_fault_at;
      if (drive_fault_at && *drive_fault_at >= duration.value_or(sc.duration))
        throw std::invalid_argument("--drive-fault-at: " + num_text(*drive_fault_at) +
                                    " s is not before the end of the run (" +
                                    num_text(duration.value_or(sc.duration)) + " s)");
      ro.mcap = mcap;
      ro.replay = replay;
      ro.tag = observer ? "observer" : "no observer";
      const std::string suffix = transport != "canopen"            ? ""
                                 : ro.torque_object == "per-mille" ? "_canopen_per_mille"
                                                                   : "_canopen";
      ro.out_dir = out ? std::filesystem::path(*out)
                       : std::filesystem::path("out") /
                             (sc.name + (observer ? "_obs" : "_noobs") + suffix);
      const json s = run_scenario(sc, ro);
      print_run(sc, ro, s);
      return run_exit_code(s, check);
    }
    if (cmd == "plant") {
#ifdef LWRCTL_HAVE_SOCKETCAN
      if (!scenario) throw std::invalid_argument("plant: which scenario? (see --help)");
      if (!can_list) throw std::invalid_argument("plant: --can IFACE[,IFACE2] is required");
      const Scenario sc = load_scenario(scenario_path(*scenario));
      RunOptions ro;
      ro.plots = plots;
      ro.duration = duration;
      ro.limits = limits;
      ro.transport = "socketcan-plant";
      if (bus_layout) ro.bus_layout = *bus_layout;
      ro.can_ifaces = parse_can_list(*can_list);
      ro.rt_priority = rt_priority;
      if (startup_timeout) ro.startup_timeout_s = *startup_timeout;
      if (sync_timeout) ro.sync_timeout_s = *sync_timeout;
      ro.mcap = mcap;
      ro.replay = replay;
      ro.tag = "plant (controller on the bus)";
      ro.out_dir = out ? std::filesystem::path(*out) : std::filesystem::path("out") / (sc.name + "_plant");
      const json s = run_scenario(sc, ro);
      print_run(sc, ro, s);
      return run_exit_code(s, check);
#else
      throw std::invalid_argument("plant: this build has no SocketCAN port");
#endif
    }
    if (cmd == "demo") {
      const auto t0 = std::chrono::steady_clock::now();
      DemoOptions d;
      if (out) d.out_dir = *out;
      d.cases = cases;
      d.plots = plots;
      d.duration = duration;
      d.limits = limits;
      d.mcap = mcap;
      d.replay = replay;
      d.transports = transport == "both" ? std::vector<std::string>{"direct", "canopen"}
                                         : std::vector<std::string>{transport};
      if (torque_object && transport == "direct")
        throw std::invalid_argument("--torque-object needs --transport canopen or both");
      if (torque_object) d.torque_object = *torque_object;
      const DemoResult res = run_demo(d);
      std::cout << res.table;
      std::cout << "demo: " << res.runs.size() << " runs in "
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()
                << " s\n";
      int rc = kExitOk;
      for (const json& s : res.runs) rc = worse(rc, run_exit_code(s, check));
      return rc;
    }
    throw std::invalid_argument("unknown command '" + cmd + "' (see --help)");
  } catch (const ScenarioError& e) {
    std::cerr << "lwrctl-sim: scenario error: " << e.what() << "\n";
    return kExitScenario;
  } catch (const std::invalid_argument& e) {
    std::cerr << "lwrctl-sim: " << e.what() << "\n";
    return kExitUsage;
  } catch (const OutputError& e) {
    std::cerr << "lwrctl-sim: output error: " << e.what() << "\n";
    return kExitOutput;
  } catch (const StartTimeout& e) {
    std::cerr << "lwrctl-sim: start-up timeout: " << e.what() << "\n";
    return kExitStartTimeout;
  } catch (const BusError& e) {
    std::cerr << "lwrctl-sim: bus error: " << e.what() << "\n";
    return kExitBus;
  } catch (const std::exception& e) {
    std::cerr << "lwrctl-sim: internal error: " << e.what() << "\n";
    return kExitInternal;
  } catch (...) {
    std::cerr << "lwrctl-sim: internal error\n";
    return kExitInternal;
  }
}

}  // namespace lwrctl::sim
