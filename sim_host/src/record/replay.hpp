#pragma once
// What a run shows when it is watched (issue 22): a decimated recording of the plant's
// frames and the controller's reply, written as a self-contained replay.html (three.js
// bundled at build time, sim_host/replay/) and, on request, as an MCAP log
// (mcap_writer.hpp). Everything recorded is taken from the run's own data (the values
// timeseries.csv writes, the plant's DH frames and collision geometry): nothing is
// recomputed here.
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "lwrctl/sim/plant.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "lwrctl/sim/transport.hpp"
#include "plant/ground_truth.hpp"

namespace lwrctl::sim {

// The replay's size bound: samples are decimated so that a run of any length stays
// below kMaxReplaySamples (the file then stays below kMaxReplayBytes, checked on write).
inline constexpr double kReplaySamplePeriod = 0.02;  // s, 50 Hz: what the eye needs (long runs)
inline constexpr double kMinReplaySamples = 1000;    // shorter runs: finer (a 15 s run: 15 ms)
inline constexpr long kMaxReplaySamples = 3000;
inline constexpr std::uintmax_t kMaxReplayBytes = 5u * 1024u * 1024u;
// Mode and collision changes kept (a run whose mode chatters every cycle would otherwise
// pass kMaxReplayBytes and lose its replay): the first ones, and the count of the rest.
inline constexpr std::size_t kMaxReplayEvents = 20000;

// A change of the controller's mode or of the collision pipeline's report, at the cycle
// it happened (not decimated).
struct ReplayEvent {
  double t = 0;
  std::uint8_t mode = 0;
  std::uint8_t contact_class = 0;  // firmware::ContactClass
  std::uint8_t link = 0;           // isolated link (0: none)
  bool reacting = false;
};

class ReplayRecorder {
 public:
  // duration, dt: of the run (for the decimation); the scenario for the static scene.
  // po: the plant's options as the run built them (the platform where the scenario put it).
  ReplayRecorder(const Scenario& sc, const TaskLayout& layout, const Plant& plant,
                 const PlantOptions& po, double duration, double dt);
  // Every cycle; keeps every `every()`-th one, and every mode / collision change.
  void on_step(long k, double t, const Measurement& m, const ControllerReply& out,
               const TruthSample& truth, const Plant& plant);
  [[nodiscard]] long every() const { return every_; }
  [[nodiscard]] std::size_t samples() const { return t_.size(); }

  // replay.html into dir (throws OutputError if it cannot be written or would pass
  // kMaxReplayBytes). Returns the file, or an empty path (with a message on stderr) if
  // the viewer was not built (no npm at build time): then nothing is written.
  std::filesystem::path write_html(const std::filesystem::path& dir, const std::string& title,
                                   const std::string& name = "replay.html") const;
  // run.mcap (mcap_writer.cpp): the same samples and events as MCAP channels.
  std::filesystem::path write_mcap(const std::filesystem::path& file) const;

  // The static scene and the samples as JSON text (compact: 4-5 significant digits).
  [[nodiscard]] std::string data_json(const std::string& title) const;

  // Recorded series (flat, per sample `stride` values), for the writers.
  struct Series {
    std::string name;
    int stride = 0;
    std::vector<double> v;
  };
  [[nodiscard]] const std::vector<double>& times() const { return t_; }
  [[nodiscard]] const std::vector<Series>& series() const { return series_; }
  [[nodiscard]] const Series& get(const std::string& name) const;
  [[nodiscard]] const std::vector<ReplayEvent>& events() const { return events_; }
  [[nodiscard]] long events_dropped() const { return events_dropped_; }
  [[nodiscard]] const std::vector<std::string>& task_labels() const { return task_labels_; }
  [[nodiscard]] const std::vector<int>& modes() const { return mode_; }

 private:
  Series& add_series(const std::string& name, int stride);
  const Scenario& sc_;
  const TaskLayout& layout_;
  long every_ = 1;
  std::string scene_;  // JSON of the static scene
  std::vector<std::string> task_labels_;
  std::vector<double> t_;
  std::vector<Series> series_;
  std::vector<int> mode_, contact_class_, coll_link_, coll_fitted_;
  std::vector<ReplayEvent> events_;
  long events_dropped_ = 0;  // changes after the first kMaxReplayEvents
  bool have_event_ = false;
  ReplayEvent last_event_{};
  // Indices into series_ (filled in the constructor; series_ does not grow afterwards).
  std::size_t frames_, tip_, q_, tau_est_, tau_true_, residual_, f_tip_, f_contact_, task_err_,
      push_point_, push_force_, coll_force_, coll_point_, imp_pos_, imp_force_, imp_point_,
      imp_contact_, blend_;
};

struct RunOptions;
// The run's replay.html (ro.replay) and run.mcap (ro.mcap) in ro.out_dir; returns what
// summary.json says of them: files, samples, bytes, the seconds spent recording
// (record_s, measured by the runner) and writing (write_s).
nlohmann::json write_replay_outputs(const ReplayRecorder& rec, const RunOptions& ro,
                                    const std::string& title, double record_s);

}  // namespace lwrctl::sim
