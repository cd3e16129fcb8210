#pragma once
// Closed loop: the firmware controller-observer driving the Bullet plant through a
// scenario; writes the CSV time series, summary.json and the plots. The pieces:
// setup (scenario -> firmware Config, plant options), transport.hpp (the seam to the
// controller), the closed loop, ground truth, statistics and output (sim_host/src/).
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim {

// lwrctl-sim exit codes (also in `lwrctl-sim --help` and docs/results.md).
enum ExitCode : int {
  kExitOk = 0,         // every requested output written completely, finite results
                       // (with --check also: no safe hold, no fallback)
  kExitInternal = 1,   // internal error (a bug)
  kExitUsage = 2,      // bad command line, or a limit exceeded because of --duration
  kExitScenario = 3,   // invalid scenario: the message names the field and the accepted range
  kExitOutput = 4,     // an output could not be written completely
  kExitNonFinite = 5,  // the run produced a non-finite value (stopped there)
  kExitCheck = 6,      // --check: a run hit the safe hold or the section 5.4 fallback
  kExitBus = 7,  // --transport canopen: the bus failed (drive fault, lost node), stopped there
  kExitPlantLimit = 8,  // the plant reached Bullet's velocity clamp or left the joint limits
                        // (it left the physics it models), stopped there
  // (9 is lwrctl-ctrl's "interrupted".)
  kExitStartTimeout = 10,  // lwrctl-sim plant: no controller configured and enabled the drives
                           // within --startup-timeout (lwrctl-ctrl: the drives did not come up)
};

// An output (CSV, summary.json, table.md, plots, the output folder) could not be written.
struct OutputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The bus could not be used (an interface that does not open, e.g. no CAN in the kernel):
// exit kExitBus, like a bus that fails during a run.
struct BusError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// The other end never came up within the start-up timeout: exit kExitStartTimeout.
struct StartTimeout : BusError {
  using BusError::BusError;
};

// Stated bounds of a run, checked before it starts (overridable, e.g. --max-steps).
struct RunLimits {
  long long max_steps = 1'000'000;              // control cycles per run
  std::uintmax_t max_csv_bytes = 256ull << 20;  // CSV bound: rows x the longest row
};

// How the messages of a run's checks name its options: the command line's flags (the
// default) or the arguments of the Python entry points (python(), lwrctl.sim.run / demo).
struct OptionNames {
  std::string duration = "--duration";
  std::string max_steps = "--max-steps";
  std::string max_csv_bytes = "--max-csv-bytes";
  std::string transport = "--transport";
  std::string torque_object = "--torque-object";
  std::string bus_layout = "--bus-layout";
  std::string drive_fault_at = "--drive-fault-at";
  std::string feedback_loss_at = "feedback_loss_at";  // no flag: library and Python callers
  std::string feedback_loss_cycles = "feedback_loss_cycles";
  std::string canopen = "--transport canopen";  // what an option of the bus needs
  std::string cases = "--cases";
  std::string transports = "--transport";  // demo
  static OptionNames python();
};

// The transport options of one run as a caller gives them (unset: not given).
struct RunRequest {
  std::string transport = "direct";
  std::optional<std::string> torque_object, bus_layout;
  std::optional<double> duration, drive_fault_at, feedback_loss_at;
  std::optional<long long> feedback_loss_cycles;
};

struct RunOptions;
// The checks of `lwrctl-sim run`'s options, for every caller that has them (the command
// line, lwrctl.sim.run): transport direct or canopen; torque object, bus layout, drive
// fault and feedback loss only with canopen, each of a valid value; a duration, a fault
// time > 0 and finite; a fault inside the run (before duration, else the scenario's
// `scenario_duration`); a feedback loss of 1 or more cycles. Throws std::invalid_argument
// naming the option as `names` does; else copies the request into `ro` (and `names`).
void apply_run_request(const RunRequest&, double scenario_duration, const OptionNames& names,
                       RunOptions& ro);

struct RunOptions {
  bool observer = true;              // observer compensation in eq. 23-25
  std::filesystem::path out_dir;     // empty: write nothing
  std::optional<double> duration;    // override the scenario's
  bool plots = true;                 // run sim_host/plot/plot_run.py (needs out_dir)
  bool progress = true;              // progress line on stderr for runs > 1 s
  std::string tag;                   // shown in the progress line
  std::string transport = "direct";  // "direct" (Controller::step in-process) or "canopen"
  // canopen only (tests): the drive of joint 4 reports an over-temperature fault from
  // this time [s] on.
  std::optional<double> drive_fault_at;
  // canopen only (tests): from this time [s] on, joint 4's feedback PDO (TPDO1) is lost
  // on the bus for feedback_loss_cycles cycles.
  std::optional<double> feedback_loss_at;
  int feedback_loss_cycles = 0;
  // canopen only: the drives' torque object, "fine" (0x2071, INTEGER32 in 0.1 mN m) or
  // "per-mille" (0x6071, CiA 402, per mille of the joint's torque limit).
  std::string torque_object = "fine";
  // canopen only: "two-fd" (the default: two CAN FD buses, docs/hal.md "Bus budget"),
  // "one-fd" or "one-classic" (every node on one bus; more than the 1 ms cycle holds on
  // a real bus, the in-process bus does not model bit time).
  std::string bus_layout = "two-fd";
  // transport "socketcan-plant" (lwrctl-sim plant): the bus file (docs/boards.md "Bus
  // file"; empty: default_bus_file()) whose node-IDs, buses and drive data the emulated
  // nodes take, and the interfaces, one per bus (empty: the file's).
  std::filesystem::path bus_file;
  std::vector<std::string> can_ifaces;
  int rt_priority = 0;              // socketcan-plant: SCHED_FIFO priority (0: normal scheduler)
  double startup_timeout_s = 20.0;  // socketcan-plant: power-on to every drive enabled
  double sync_timeout_s = 1.0;      // socketcan-plant: no SYNC for this long: controller gone
  RunLimits limits;
  bool replay = true;  // replay.html in out_dir (issue 22; sim_host/src/replay.hpp)
  bool mcap = false;   // run.mcap in out_dir (issue 22)
  OptionNames names;   // of the limit checks' messages (duration, max steps, CSV bound)
};

// Runs one scenario and returns its summary (the content of summary.json). A run
// whose plant state, ground truth or controller output becomes non-finite stops there
// and reports result.status = "non_finite"; "safe_hold" / "fallback" if the
// controller went there; else "ok". Throws ScenarioError if the scenario is invalid
// (also when the controller rejects it), std::invalid_argument if RunOptions::duration
// is, OutputError if an output could not be written.
nlohmann::json run_scenario(const Scenario&, const RunOptions&);

// The exit code a finished run's summary stands for: kExitNonFinite, kExitCheck (only
// with check) or kExitOk.
int run_exit_code(const nlohmann::json& summary, bool check);

struct DemoOptions {
  std::filesystem::path out_dir = "out/demo";
  std::vector<std::string> cases = {"case1", "case2", "case3"};
  bool plots = true;
  std::optional<double> duration;
  RunLimits limits;
  // "direct" and/or "canopen"; the table is the first transport's, with two, a second
  // table puts both side by side (same runs, RMS per window).
  std::vector<std::string> transports = {"direct"};
  std::string torque_object = "fine";  // of the canopen runs (RunOptions::torque_object)
  bool mcap = false, replay = true;    // RunOptions::mcap, ::replay of every run (issue 22)
  OptionNames names;                   // of the checks' messages (duration, cases, transports)
};
struct DemoResult {
  std::string table;                 // markdown, also written to out_dir/table.md
  std::vector<nlohmann::json> runs;  // summaries, with and without the observer per case
};

// The demo: every case with and without the observer compensation, then one table
// (case, task, interval, error with observer, error without, ratio). Returns it as
// markdown; also writes DIR/table.md and DIR/<case>_{obs,noobs}/... Throws
// std::invalid_argument for a transport other than direct or canopen (one or two,
// distinct), a duration not > 0, or two cases of one scenario name (one folder).
DemoResult run_demo(const DemoOptions&);
std::string run_demo(const std::filesystem::path& out_dir, const std::vector<std::string>& cases,
                     bool plots, std::optional<double> duration);
// Windows without samples show "no data"; runs that did not end "ok" are marked in
// their cells and listed below the table.
std::string comparison_table(const std::vector<std::pair<nlohmann::json, nlohmann::json>>& runs);
// The same cases through two transports: (direct, canopen) summaries per case and
// observer setting, RMS per kept window side by side, non-ok runs marked.
std::string transport_table(const std::vector<std::pair<nlohmann::json, nlohmann::json>>& runs);

// The command line of lwrctl-sim (returns the exit code).
int cli_main(int argc, char** argv);

}  // namespace lwrctl::sim
