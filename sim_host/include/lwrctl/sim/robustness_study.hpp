#pragma once
// The randomized robustness study of issue 18 (docs/results.md, "Robustness"): the
// paper's Cases I-III, with and without the observer, each run under conditions drawn
// from the design region (sensor noise, quantization, one-sample glitches of q and qd,
// sensor delay, force noise and bias, link masses and inertias 0.6-1.5x, viscous and
// Coulomb friction, pushes of 5-40 N on random links, points and directions), and each
// compared with its nominal twin: the same case and pushes on the nominal plant with
// exact sensors. Every run is a scenario document; the worst ones are written out as
// scenario files that reproduce them.
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "lwrctl/firmware/sensing.hpp"

namespace lwrctl::sim {

struct RobustnessOptions {
  int count = 60;  // sampled runs (cycling through the cases and observer on/off)
  std::uint64_t seed = 1;
  int jobs = 1;                   // runs in parallel
  double duration = 6.0;          // s per run: contact/settling 0-2 s, push A at 2 s, B at 4 s
  std::filesystem::path out_dir;  // empty: write nothing; else robustness.json, table.md,
                                  // the worst runs' scenario files
  int worst = 5;                  // how many of the worst runs are listed (and written out)
  bool progress = true;
  // The controller's velocity estimator (firmware sensing.hpp, SensorModel::estimator) in
  // every run and its twins; off (default, the firmware's default): the checked
  // measurements as they are.
  bool estimator = false;
  double estimator_process_scale = firmware::SensorModel{}.estimator_process_scale;
};

struct RobustnessResult {
  std::string table;    // markdown
  nlohmann::json json;  // every run's conditions and figures, and the aggregates
};

// Throws std::invalid_argument for options out of range, OutputError if an output cannot
// be written.
RobustnessResult run_robustness_study(const RobustnessOptions&);

// The design region of the study's push torque: a push whose largest joint torque at the
// start pose exceeds this share of the fallback limit is outside it (the other share is
// the model error of a plant 0.6-1.5x the model, which the observer's residual sees too).
// A run whose nominal twin does not hold (the push alone throws the nominal arm against a
// limit) is outside it too.
inline constexpr double kDesignPushShare = 0.5;

}  // namespace lwrctl::sim
