// The command line of lwrctl-sim.
#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "lwrctl/emulated/eds.hpp"
#include "lwrctl/sim/collision_study.hpp"
#include "lwrctl/sim/robustness_study.hpp"
#include "lwrctl/sim/runner.hpp"
#include "report/output.hpp"
#ifdef LWRCTL_HAVE_SOCKETCAN
#include "bus/socketcan_nodes.hpp"
#include "lwrctl/board/config_file.hpp"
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
  lwrctl-sim plant NAME|FILE [--bus BUS.json] [--can IFACE[,IFACE2]] [--duration S]
                   [--out DIR] [--no-plots] [--rt-priority N]
                   [--startup-timeout S] [--sync-timeout S] [--mcap] [--no-replay]
  lwrctl-sim collisions [--count N] [--pushes N] [--seed S | --seeds A..B|A,B,..]
                        [--tuning-seeds A,B|none] [--jobs J] [--window S] [--no-false-alarms]
                        [--sensor-noise] [--q-noise R] [--qd-noise R] [--encoder-counts N]
                        [--sensor-delay D] [--mass-error F] [--friction] [--derived-levels]
                        [--noise-bound] [--estimator on|off] [--velocity-window N]
                        [--velocity-window-baseline L]
                        [--out DIR] [--trace-index I]
  lwrctl-sim collisions --trace FILE.json --out DIR
  lwrctl-sim robustness [--count N] [--seed S] [--jobs J] [--duration S] [--worst K]
                        [--estimator on|off] [--estimator-scale X] [--out DIR]
  lwrctl-sim --help

run    one scenario (NAME = case1, case2, case3 from sim_host/scenarios/, or a JSON
       file). Writes DIR/timeseries.csv, DIR/summary.json and DIR/*.png
       (default DIR: out/NAME_obs or out/NAME_noobs). --no-observer switches the
       observer compensation off (the observer still estimates, for the plots).
plant  the plant side of the two-process loop (issue 10, docs/vcan.md): the Bullet plant
       with the emulated drives and the force sensor on SocketCAN, one physics step
       per SYNC of the controller (lwrctl-ctrl or lwrctl-board on the same interfaces).
       The nodes are those of the bus file (--bus, default the committed
       firmware/boards/linux/config/bus_two_fd.json, the controller's default too):
       node-IDs, bus of each node, classic or FD, encoder counts, gear ratio, rated
       torque (docs/boards.md "Bus file"), each node's object dictionary from the
       CiA 306 EDS file its `eds` names (without: the committed lwrctl_drive.eds,
       lwrctl_ft_sensor.eds); --can names the interfaces, one per bus of the file,
       instead of the file's (the VM tests: --can vcan0,vcan2). A bad bus file or EDS:
       exit 3 naming the file and the key (EDS: section and line), nothing opened.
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
       controller, whose levels rise by z sigma of that noise (z from the stated
       false-alarm target, firmware derive_detection_levels()); --mass-error F: the
       impact and push runs' masses x (1 +- F), --friction: with friction;
       --derived-levels: the impact levels derived from the stated model uncertainty
       instead of the tuned ones (docs/collisions.md); the levels' noise terms are
       those at the arm's pose (--noise-bound: their bound over the joint range);
       --estimator on: every run with the velocity estimator (sensing.estimator), the
       noise terms through its filter. --velocity-window N: every run with the
       velocity-window impact test of N cycles (firmware velocity_window, aligned with
       the sensor delay; docs/collisions.md "The velocity-window test"), less the
       innovation of the L cycles before it (--velocity-window-baseline L), its model
       term derived from the stated model uncertainty with --derived-window-levels
       (firmware velocity_window_model()) instead of the tuned one.
       --trace FILE.json: one impact scenario traced every cycle into DIR/trace.csv
       (sim_host/plot/plot_collision.py).
robustness  the randomized robustness study of docs/results.md (issue 18): N runs
       (default 60) cycling through Cases I-III with and without the observer, each
       under conditions drawn with --seed S from the design region (sensor noise,
       quantization, one-sample glitches of q and qd, delay, force noise and bias,
       link masses 0.6-1.5x, friction, pushes of 5-40 N on random links), each with
       its nominal twin; --jobs J runs in parallel (default 1); --duration S per run
       (default 6); prints one table, writes DIR/robustness.json, DIR/table.md and the
       --worst K runs (default 5) as scenario files that reproduce them (default DIR:
       out/robustness). --estimator on: the controller with its velocity estimator
       (sensing.estimator, docs/controller.md; default off, as in the firmware) in every
       run and its twins; --estimator-scale X its process noise scale (default 1).
       --window S: each impact run's length (default 0.8 s), --case-duration S: each
       false-alarm run's at most (default 15 s); both 0.001 to 1000 s (at most
       --max-steps' default of cycles), else exit 2.
       Exit 0 when every run was made, whatever they showed.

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
                 fault at t = S, S > 0 and before the end of the run (tests the fault
                 path: exit 7, result "bus_fault").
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
  std::vector<std::uint64_t> sorted = out;
  std::sort(sorted.begin(), sorted.end());
  if (const auto d = std::adjacent_find(sorted.begin(), sorted.end()); d != sorted.end())
    throw std::invalid_argument(std::string(opt) + ": seed " + std::to_string(*d) +
                                " is given twice (it would count twice in the pooled figures)");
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
              << ") STOPPED at t = " << r[status]["t"].get<double>()
              << " s: " << (status == "plant_limit" ? "the plant left its physics: " : "")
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

// ---------------------------------------------------------------------------
// The options as tables: one row per option, the commands that take it, whether it
// takes a value, and what it sets. parse_options() reads the command line against a
// table, so every option is named once, with its checks beside it.
enum Command : unsigned { kRun = 1u, kDemo = 2u, kPlant = 4u, kCollisions = 8u, kRobustness = 16u };

template <class Args>
struct Option {
  const char* name;
  unsigned commands;  // Command bits
  bool takes_value;
  void (*apply)(Args&, const std::string& value);
};

// Returns false when the command line asked for --help (printed).
template <class Args, std::size_t N>
bool parse_options(const std::vector<std::string>& a, Command cmd,
                   const std::array<Option<Args>, N>& table, Args& args,
                   bool (*positional)(Args&, const std::string&) = nullptr) {
  std::array<bool, N> seen{};  // an option given twice is refused, not "the last one wins"
  for (std::size_t i = 1; i < a.size(); ++i) {
    if (a[i] == "--help" || a[i] == "-h") {
      std::cout << kUsage;
      return false;
    }
    const Option<Args>* opt = nullptr;
    for (const Option<Args>& o : table)
      if ((o.commands & cmd) != 0u && a[i] == o.name) opt = &o;
    if (opt == nullptr) {
      if (positional != nullptr && a[i].rfind("--", 0) != 0 && positional(args, a[i])) continue;
      throw std::invalid_argument("unknown argument '" + a[i] + "' (see --help)");
    }
    bool& once = seen[static_cast<std::size_t>(opt - table.data())];
    if (once) throw std::invalid_argument(std::string(opt->name) + " is given twice");
    once = true;
    if (!opt->takes_value) {
      opt->apply(args, std::string());
      continue;
    }
    if (i + 1 >= a.size()) throw std::invalid_argument(std::string(opt->name) + " needs a value");
    opt->apply(args, a[++i]);
  }
  return true;
}

int count_option(const char* opt, const std::string& v, unsigned long long lo,
                 unsigned long long hi) {
  return static_cast<int>(parse_count(opt, v, lo, hi));
}

// lwrctl-sim collisions
struct CollisionsArgs {
  StudyOptions so;
  std::optional<std::string> trace, out;
};

using CollisionsOption = Option<CollisionsArgs>;
const std::array<CollisionsOption, 25> kCollisionsOptions{{
    {"--count", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.count = count_option("--count", v, 0, 100000);
     }},
    {"--pushes", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.pushes = count_option("--pushes", v, 0, 100000);
     }},
    {"--seed", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.seed = parse_count("--seed", v, 0, 1ull << 53);
     }},
    {"--seeds", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) { c.so.seeds = parse_seed_list("--seeds", v); }},
    {"--tuning-seeds", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.tuning_seeds =
           v == "none" ? std::vector<std::uint64_t>{} : parse_seed_list("--tuning-seeds", v);
     }},
    {"--jobs", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) { c.so.jobs = count_option("--jobs", v, 1, 64); }},
    {"--window", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) { c.so.window = parse_duration("--window", v); }},
    {"--case-duration", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.case_duration = parse_duration("--case-duration", v);
     }},
    {"--no-false-alarms", kCollisions, false,
     [](CollisionsArgs& c, const std::string&) { c.so.false_alarms = false; }},
    // The robustness study's sensors (issue 18): q 1e-4 rad, qd 1e-2 rad/s, 2^16 counts
    // per revolution, one cycle of delay.
    {"--sensor-noise", kCollisions, false,
     [](CollisionsArgs& c, const std::string&) {
       c.so.q_noise = 1e-4;
       c.so.qd_noise = 1e-2;
       c.so.encoder_counts_per_rev = 65536;
       c.so.sensor_delay = 1;
     }},
    {"--q-noise", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.q_noise = parse_number("--q-noise", v, 0, 0.01, false, "rad");
     }},
    {"--qd-noise", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.qd_noise = parse_number("--qd-noise", v, 0, 1, false, "rad/s");
     }},
    {"--encoder-counts", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       // 0 (no quantization) or the scenario files' range.
       const auto n = parse_count("--encoder-counts", v, 0, 1000000000);
       if (n != 0 && static_cast<double>(n) < kEncoderCountsMin)
         throw std::invalid_argument("--encoder-counts: expected 0 (no quantization) or " +
                                     std::to_string(static_cast<long>(kEncoderCountsMin)) +
                                     " to 1000000000 counts per revolution, got '" + v + "'");
       c.so.encoder_counts_per_rev = static_cast<double>(n);
     }},
    {"--sensor-delay", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       // Stated to the controller too (SensorModel::prediction_delay_cycles, the window's
       // velocity_window_delay): at most kMaxVelocityWindowDelay cycles.
       c.so.sensor_delay =
           count_option("--sensor-delay", v, 0, lwrctl::firmware::kMaxVelocityWindowDelay);
     }},
    {"--derived-levels", kCollisions, false,
     [](CollisionsArgs& c, const std::string&) { c.so.derived_levels = true; }},
    {"--velocity-window", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.velocity_window = count_option("--velocity-window", v, 0, 8);
     }},
    {"--velocity-window-baseline", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.velocity_window_baseline = count_option("--velocity-window-baseline", v, 0, 32);
     }},
    {"--derived-window-levels", kCollisions, false,
     [](CollisionsArgs& c, const std::string&) { c.so.derived_window_levels = true; }},
    {"--noise-bound", kCollisions, false,
     [](CollisionsArgs& c, const std::string&) { c.so.noise_at_pose = false; }},
    {"--estimator", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       if (v != "on" && v != "off")
         throw std::invalid_argument("--estimator: expected on or off, got '" + v + "'");
       c.so.estimator = v == "on";
     }},
    {"--mass-error", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.mass_error = parse_number("--mass-error", v, 0, 0.5);
     }},
    {"--friction", kCollisions, false,
     [](CollisionsArgs& c, const std::string&) { c.so.friction = true; }},
    {"--out", kCollisions, true, [](CollisionsArgs& c, const std::string& v) { c.out = v; }},
    {"--trace", kCollisions, true, [](CollisionsArgs& c, const std::string& v) { c.trace = v; }},
    {"--trace-index", kCollisions, true,
     [](CollisionsArgs& c, const std::string& v) {
       c.so.trace_index = count_option("--trace-index", v, 0, 100000);
     }},
}};

int collisions_main(const std::vector<std::string>& a) {
  CollisionsArgs c;
  if (!parse_options(a, kCollisions, kCollisionsOptions, c)) return kExitOk;
  const auto given = [&](const char* name) {
    return std::find(a.begin(), a.end(), name) != a.end();
  };
  if (given("--seed") && given("--seeds"))
    throw std::invalid_argument("--seed and --seeds: give one of them");
  if (c.trace) {
    // --trace runs one scenario: every study option would be ignored.
    for (const CollisionsOption& o : kCollisionsOptions)
      if (std::string(o.name) != "--trace" && std::string(o.name) != "--out" && given(o.name))
        throw std::invalid_argument(std::string("--trace FILE runs that scenario alone: ") +
                                    o.name + " does not apply to it");
  }
  if (c.so.velocity_window == 0) {
    for (const char* o : {"--velocity-window-baseline", "--derived-window-levels"})
      if (given(o))
        throw std::invalid_argument(std::string(o) + " needs --velocity-window N (N >= 1)");
  }
  const std::filesystem::path dir = c.out ? *c.out : "out/collisions";
  if (c.trace) {
    // The scenario first: a missing or bad one is exit 3 with no folder made.
    const std::filesystem::path file = scenario_path(*c.trace);
    (void)load_scenario(file);
    make_output_dir(dir);
    const json f = trace_impact_scenario(file, dir / "trace.csv");
    std::cout << f.dump(1) << "\n" << (dir / "trace.csv").string() << "\n";
    return kExitOk;
  }
  c.so.out_dir = dir;
  const StudyResult r = run_collision_study(c.so);
  std::cout << r.table;
  return kExitOk;
}

// lwrctl-sim robustness
struct RobustnessArgs {
  RobustnessOptions ro;
  std::optional<std::string> out;
};

const std::array<Option<RobustnessArgs>, 8> kRobustnessOptions{{
    {"--count", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) {
       r.ro.count = count_option("--count", v, 1, 100000);
     }},
    {"--seed", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) {
       r.ro.seed = parse_count("--seed", v, 0, 1ull << 53);
     }},
    {"--jobs", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) { r.ro.jobs = count_option("--jobs", v, 1, 64); }},
    {"--worst", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) {
       r.ro.worst = count_option("--worst", v, 0, 1000);
     }},
    {"--duration", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) {
       r.ro.duration = parse_duration("--duration", v);
     }},
    {"--out", kRobustness, true, [](RobustnessArgs& r, const std::string& v) { r.out = v; }},
    {"--estimator", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) {
       if (v != "on" && v != "off")
         throw std::invalid_argument("--estimator: expected on or off, got '" + v + "'");
       r.ro.estimator = v == "on";
     }},
    {"--estimator-scale", kRobustness, true,
     [](RobustnessArgs& r, const std::string& v) {
       r.ro.estimator_process_scale = parse_number("--estimator-scale", v, 0.01, 100);
     }},
}};

int robustness_main(const std::vector<std::string>& a) {
  RobustnessArgs r;
  if (!parse_options(a, kRobustness, kRobustnessOptions, r)) return kExitOk;
  if (!r.ro.estimator && std::find(a.begin(), a.end(), "--estimator-scale") != a.end())
    throw std::invalid_argument("--estimator-scale needs --estimator on");
  r.ro.out_dir = r.out ? *r.out : "out/robustness";
  const RobustnessResult res = run_robustness_study(r.ro);
  std::cout << res.table;
  return kExitOk;
}

// lwrctl-sim run, demo and plant
struct RunArgs {
  Command cmd = kRun;
  std::optional<std::string> scenario, out;
  std::optional<double> duration, drive_fault_at;
  std::string transport;
  std::optional<std::string> torque_object, bus_layout, can_list, bus_file;
  bool observer = true, plots = true, check = false;
  bool mcap = false, replay = true;  // issue 22
  int rt_priority = 0;
  std::optional<double> startup_timeout, sync_timeout;
  RunLimits limits;
  std::vector<std::string> cases = {"case1", "case2", "case3"};
};

using RunOption = Option<RunArgs>;
const std::array<RunOption, 20> kRunOptions{{
    {"--no-observer", kRun, false, [](RunArgs& r, const std::string&) { r.observer = false; }},
    {"--transport", kRun | kDemo, true,
     [](RunArgs& r, const std::string& v) {
       r.transport = v;
       const bool demo = r.cmd == kDemo;
       if (v != "direct" && v != "canopen" && (v != "both" || !demo))
         throw std::invalid_argument(demo ? "--transport: expected direct, canopen or both"
                                          : "--transport: expected direct or canopen");
     }},
    {"--torque-object", kRun | kDemo, true,
     [](RunArgs& r, const std::string& v) {
       if (v != "fine" && v != "per-mille")
         throw std::invalid_argument("--torque-object: expected fine or per-mille, got '" +
                                     v.substr(0, 40) + "'");
       r.torque_object = v;
     }},
    {"--can", kPlant, true, [](RunArgs& r, const std::string& v) { r.can_list = v; }},
    {"--bus", kPlant, true,
     [](RunArgs& r, const std::string& v) {
       if (v.empty()) throw std::invalid_argument("--bus: expected a bus file");
       r.bus_file = v;
     }},
    {"--startup-timeout", kPlant, true,
     [](RunArgs& r, const std::string& v) {
       r.startup_timeout = parse_duration("--startup-timeout", v);
     }},
    {"--sync-timeout", kPlant, true,
     [](RunArgs& r, const std::string& v) {
       r.sync_timeout = parse_duration("--sync-timeout", v);
     }},
    {"--rt-priority", kPlant, true,
     [](RunArgs& r, const std::string& v) {
       r.rt_priority = count_option("--rt-priority", v, 1, 99);
     }},
    {"--bus-layout", kRun, true,
     [](RunArgs& r, const std::string& v) {
       if (v != "two-fd" && v != "one-fd" && v != "one-classic")
         throw std::invalid_argument("--bus-layout: expected two-fd, one-fd or one-classic, got '" +
                                     v.substr(0, 40) + "'");
       r.bus_layout = v;
     }},
    {"--drive-fault-at", kRun, true,
     [](RunArgs& r, const std::string& v) {
       r.drive_fault_at = parse_duration("--drive-fault-at", v);
     }},
    {"--mcap", kRun | kDemo | kPlant, false, [](RunArgs& r, const std::string&) { r.mcap = true; }},
    {"--no-replay", kRun | kDemo | kPlant, false,
     [](RunArgs& r, const std::string&) { r.replay = false; }},
    {"--no-plots", kRun | kDemo | kPlant, false,
     [](RunArgs& r, const std::string&) { r.plots = false; }},
    {"--check", kRun | kDemo | kPlant, false,
     [](RunArgs& r, const std::string&) { r.check = true; }},
    {"--out", kRun | kDemo | kPlant, true,
     [](RunArgs& r, const std::string& v) {
       if (v.empty()) throw std::invalid_argument("--out: expected a folder");
       r.out = v;
     }},
    {"--scenario", kRun | kPlant, true,
     [](RunArgs& r, const std::string& v) {
       if (r.scenario) throw std::invalid_argument("run: one scenario only (see --help)");
       r.scenario = v;
     }},
    {"--duration", kRun | kDemo | kPlant, true,
     [](RunArgs& r, const std::string& v) { r.duration = parse_duration("--duration", v); }},
    {"--max-steps", kRun | kDemo | kPlant, true,
     [](RunArgs& r, const std::string& v) {
       r.limits.max_steps =
           static_cast<long long>(parse_count("--max-steps", v, 1, 1000000000000ull));
     }},
    {"--max-csv-bytes", kRun | kDemo | kPlant, true,
     [](RunArgs& r, const std::string& v) {
       r.limits.max_csv_bytes = parse_count("--max-csv-bytes", v, 1, 1ull << 50);
     }},
    {"--cases", kDemo, true,
     [](RunArgs& r, const std::string& v) {
       r.cases.clear();
       std::stringstream ss(v);
       for (std::string c; std::getline(ss, c, ',');)
         if (!c.empty()) r.cases.push_back(c);
       if (r.cases.empty())
         throw std::invalid_argument("--cases: expected a list like case1,case3");
     }},
}};

// run and plant take the scenario as their one positional argument.
bool scenario_argument(RunArgs& r, const std::string& v) {
  if (r.cmd == kDemo || r.scenario) return false;
  r.scenario = v;
  return true;
}

int run_main(const RunArgs& r) {
  if (!r.scenario) throw std::invalid_argument("run: which scenario? (see --help)");
  const Scenario sc = load_scenario(scenario_path(*r.scenario));
  RunOptions ro;
  ro.observer = r.observer;
  ro.plots = r.plots;
  ro.limits = r.limits;
  // The checks lwrctl.sim.run makes too (apply_run_request, runner.hpp).
  RunRequest req;
  req.transport = r.transport;
  req.torque_object = r.torque_object;
  req.bus_layout = r.bus_layout;
  req.duration = r.duration;
  req.drive_fault_at = r.drive_fault_at;
  apply_run_request(req, sc.duration, OptionNames{}, ro);
  const bool canopen = r.transport == "canopen";
  ro.mcap = r.mcap;
  ro.replay = r.replay;
  ro.tag = r.observer ? "observer" : "no observer";
  const std::string suffix = !canopen                          ? ""
                             : ro.torque_object == "per-mille" ? "_canopen_per_mille"
                                                               : "_canopen";
  ro.out_dir =
      r.out ? std::filesystem::path(*r.out)
            : std::filesystem::path("out") / (sc.name + (r.observer ? "_obs" : "_noobs") + suffix);
  const json s = run_scenario(sc, ro);
  print_run(sc, ro, s);
  return run_exit_code(s, r.check);
}

int plant_main(const RunArgs& r) {
#ifdef LWRCTL_HAVE_SOCKETCAN
  if (!r.scenario) throw std::invalid_argument("plant: which scenario? (see --help)");
  const Scenario sc = load_scenario(scenario_path(*r.scenario));
  RunOptions ro;
  ro.plots = r.plots;
  ro.duration = r.duration;
  ro.limits = r.limits;
  ro.transport = "socketcan-plant";
  if (r.bus_file) ro.bus_file = *r.bus_file;
  if (r.can_list) ro.can_ifaces = parse_can_list(*r.can_list);
  ro.rt_priority = r.rt_priority;
  if (r.startup_timeout) ro.startup_timeout_s = *r.startup_timeout;
  if (r.sync_timeout) ro.sync_timeout_s = *r.sync_timeout;
  ro.mcap = r.mcap;
  ro.replay = r.replay;
  ro.tag = "plant (controller on the bus)";
  ro.out_dir =
      r.out ? std::filesystem::path(*r.out) : std::filesystem::path("out") / (sc.name + "_plant");
  const json s = run_scenario(sc, ro);
  print_run(sc, ro, s);
  return run_exit_code(s, r.check);
#else
  (void)r;
  throw std::invalid_argument("plant: this build has no SocketCAN port");
#endif
}

int demo_main(const RunArgs& r) {
  const auto t0 = std::chrono::steady_clock::now();
  DemoOptions d;
  if (r.out) d.out_dir = *r.out;
  d.cases = r.cases;
  d.plots = r.plots;
  d.duration = r.duration;
  d.limits = r.limits;
  d.mcap = r.mcap;
  d.replay = r.replay;
  d.transports = r.transport == "both" ? std::vector<std::string>{"direct", "canopen"}
                                       : std::vector<std::string>{r.transport};
  if (r.torque_object && r.transport == "direct")
    throw std::invalid_argument("--torque-object needs --transport canopen or both");
  if (r.torque_object) d.torque_object = *r.torque_object;
  const DemoResult res = run_demo(d);
  std::cout << res.table;
  std::cout << "demo: " << res.runs.size() << " runs in "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()
            << " s\n";
  int rc = kExitOk;
  for (const json& s : res.runs) rc = worse(rc, run_exit_code(s, r.check));
  return rc;
}

int command_main(const std::vector<std::string>& a) {
  const std::string& cmd = a[0];
  if (cmd == "collisions") return collisions_main(a);
  if (cmd == "robustness") return robustness_main(a);
  RunArgs r;
  if (cmd == "run")
    r.cmd = kRun;
  else if (cmd == "demo")
    r.cmd = kDemo;
  else if (cmd == "plant")
    r.cmd = kPlant;
  else
    throw std::invalid_argument("unknown command '" + cmd + "' (see --help)");
  r.transport = r.cmd == kDemo ? "both" : "direct";
  if (!parse_options(a, r.cmd, kRunOptions, r, scenario_argument)) return kExitOk;
  switch (r.cmd) {
    case kRun:
      return run_main(r);
    case kPlant:
      return plant_main(r);
    default:
      return demo_main(r);
  }
}

}  // namespace

int cli_main(int argc, char** argv) {
  std::vector<std::string> a(argv + 1, argv + argc);
  if (a.empty() || a[0] == "--help" || a[0] == "-h" || a[0] == "help") {
    std::cout << kUsage;
    return a.empty() ? kExitUsage : kExitOk;
  }
  try {
    return command_main(a);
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
#ifdef LWRCTL_HAVE_SOCKETCAN
  } catch (const board::ConfigError& e) {
    // A bad bus file (plant --bus): exit 3 like a bad scenario, before any interface opens.
    std::cerr << "lwrctl-sim: bus file error: " << e.what() << "\n";
    return kExitScenario;
#endif
  } catch (const emulated::eds::Error& e) {
    // A bad EDS of an emulated node (CiA 306): file, section and line; exit 3 as a bad bus file.
    std::cerr << "lwrctl-sim: EDS error: " << e.what() << "\n";
    return kExitScenario;
  } catch (const std::exception& e) {
    std::cerr << "lwrctl-sim: internal error: " << e.what() << "\n";
    return kExitInternal;
  } catch (...) {
    std::cerr << "lwrctl-sim: internal error\n";
    return kExitInternal;
  }
}

}  // namespace lwrctl::sim
