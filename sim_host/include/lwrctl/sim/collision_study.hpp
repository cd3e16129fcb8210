#pragma once
// The randomized collision study of issue 12 (docs/collisions.md): seeded real impacts
// (Impactor, plant.hpp) on the Bullet plant during the paper's Cases I-III, each run with
// the reflex and without any reaction, and the false-alarm runs (the cases with their
// pushes, model mismatch, fast free motion). Everything it reports is measured on the
// firmware's Output::collision against the contact manifolds' ground truth.
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace lwrctl::sim {

struct StudyOptions {
  // The option names in check_study_options()' messages: the command line's ("--count",
  // "--window") or, from the Python module, its arguments ("count", "window").
  bool python_names = false;
  int count = 200;         // randomized impacts per seed
  int pushes = 60;         // randomized pushing bodies (Impactor::push_time) per seed
  std::uint64_t seed = 1;  // the seed when `seeds` is empty
  // Several seeds (--seeds A..B): the study once per seed, every figure per seed and its
  // spread (min / median / max) over the seeds not in tuning_seeds, and pooled over them.
  std::vector<std::uint64_t> seeds;
  // The seeds the levels were tuned on (docs/collisions.md): listed and marked in the
  // output, left out of the spread and the pooled figures.
  std::vector<std::uint64_t> tuning_seeds = {1};
  int jobs = 1;               // runs in parallel
  double window = 0.8;        // s simulated per impact run (impact at 0.15-0.35 s)
  bool false_alarms = true;   // also the false-alarm runs
  double case_duration = 15;  // s of each Case I-III false-alarm run (their pushes)
  // The plant's sensors in every run (plant.sensor), stated to the controller as its
  // sensor model (sensing) with the levels raised by that noise (collision noise_levels):
  // q and qd noise (standard deviations), encoder counts per revolution (0: exact), delay.
  double q_noise = 0, qd_noise = 0, encoder_counts_per_rev = 0;
  int sensor_delay = 0;  // cycles
  // Impact and push runs: every link's mass and inertia x (1 +- mass_error), the sign
  // drawn per run; with friction also the false-alarm runs' viscous and Coulomb friction.
  double mass_error = 0;
  bool friction = false;
  // Every run with the impact levels derived from the stated model uncertainty
  // (scenario collision derived_levels) instead of the tuned ones.
  bool derived_levels = false;
  // With sensor noise: the noise terms at the arm's pose (scenario collision noise_at_pose,
  // the default); false (--noise-bound): their bound over the joint range.
  bool noise_at_pose = true;
  // Every run with the velocity-window impact test of N cycles (scenario collision
  // velocity_window; 0 off), aligned with the plant's sensor delay (sensor_delay).
  int velocity_window = 0;
  int velocity_window_baseline = 20;  // its baseline L (cycles; 0 none; the firmware default)
  // Its model term from the stated model uncertainty (scenario collision
  // derived_window_levels) instead of the tuned t_W and s.
  bool derived_window_levels = false;
  // Every run with the firmware's velocity estimator (scenario sensing estimator): the
  // observers' momentum from the filtered qd, the levels' noise terms through the filter.
  bool estimator = false;
  std::filesystem::path out_dir;  // empty: write nothing; else study.json, table.md, traces
  bool progress = true;
  // >= 0: also trace impact `trace_index`'s run without reaction every cycle into
  // out_dir/impact_<index>.csv (the columns of trace_impact_scenario); the first seed.
  int trace_index = -1;
};

struct StudyResult {
  std::string table;    // markdown
  nlohmann::json json;  // every impact and the aggregates
};

StudyResult run_collision_study(const StudyOptions&);

// One scenario with impactors, traced every cycle (residuals, levels, class, mode,
// ground truth) into `csv`; returns the run's figures (as in the study's JSON).
nlohmann::json trace_impact_scenario(const std::filesystem::path& scenario,
                                     const std::filesystem::path& csv);

}  // namespace lwrctl::sim
