#pragma once
// Closed loop: the firmware controller-observer driving the Bullet plant through a
// scenario; writes the CSV time series, summary.json and the plots.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim {

struct RunOptions {
  bool observer = true;                // observer compensation in eq. 23-25
  std::filesystem::path out_dir;       // empty: write nothing
  std::optional<double> duration;      // override the scenario's
  bool plots = true;                   // run sim_host/plot/plot_run.py (needs out_dir)
  bool progress = true;                // progress line on stderr for runs > 1 s
  std::string tag;                     // shown in the progress line
};

// Runs one scenario and returns its summary (the content of summary.json). Throws
// std::runtime_error if the controller rejects the configuration.
nlohmann::json run_scenario(const Scenario&, const RunOptions&);

// The demo: every case with and without the observer compensation, then one table
// (case, task, interval, error with observer, error without, ratio). Returns it as
// markdown; also writes DIR/table.md and DIR/<case>_{obs,noobs}/...
std::string run_demo(const std::filesystem::path& out_dir, const std::vector<std::string>& cases,
                     bool plots, std::optional<double> duration);
std::string comparison_table(const std::vector<std::pair<nlohmann::json, nlohmann::json>>& runs);

// The command line of lwrctl-sim (returns the exit code).
int cli_main(int argc, char** argv);

}  // namespace lwrctl::sim
