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

namespace lwrctl::sim {

struct StudyOptions {
  int count = 200;             // randomized impacts
  int pushes = 60;             // randomized pushing bodies (Impactor::push_time)
  std::uint64_t seed = 1;
  double window = 0.8;         // s simulated per impact run (impact at 0.15-0.35 s)
  bool false_alarms = true;    // also the false-alarm runs
  double case_duration = 15;   // s of each Case I-III false-alarm run (their pushes)
  std::filesystem::path out_dir;  // empty: write nothing; else study.json, table.md, traces
  bool progress = true;
  // >= 0: also trace impact `trace_index`'s run without reaction every cycle into
  // out_dir/impact_<index>.csv (the columns of trace_impact_scenario).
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
