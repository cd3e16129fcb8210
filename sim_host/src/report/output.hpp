#pragma once
// Output of a run: the CSV time series (CsvWriter), summary.json (make_summary) and the
// plots. Every write is checked: a failure throws OutputError naming the file.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "plant/ground_truth.hpp"
#include "lwrctl/sim/runner.hpp"
#include "report/statistics.hpp"

namespace lwrctl::sim {

// A task statistic for the tables: "1.234 mm" (unit m), "0.123 N" (unit N), "1.23e-03"
// (otherwise); "no data" where the window had no sample (a JSON null).
std::string format_task_value(const nlohmann::json& v, const std::string& unit);

class CsvWriter {
 public:
  // Opens `file` and writes the header. max_bytes: the run stops with OutputError
  // before the file would grow beyond it (the plan checks the bound beforehand).
  CsvWriter(std::filesystem::path file, const TaskLayout& layout, std::uintmax_t max_bytes);
  void write(double t, const Measurement& m, const ControllerReply& out, const TruthSample& truth,
             double push_scale);
  // Flushes and closes; throws OutputError if any byte did not make it.
  void close();
  [[nodiscard]] std::uintmax_t bytes() const { return bytes_; }
  [[nodiscard]] long rows() const { return rows_; }
  [[nodiscard]] const std::filesystem::path& file() const { return file_; }

  [[nodiscard]] static std::string header(const TaskLayout& layout);
  // Upper bound of the length of one row for times up to t_max (every value at its
  // longest printed form, e.g. ",-1.234567e-308").
  [[nodiscard]] static std::uintmax_t max_row_bytes(const TaskLayout& layout, double t_max);

 private:
  void put(std::string_view s);
  std::filesystem::path file_;
  const TaskLayout& layout_;
  std::uintmax_t max_bytes_;
  std::ofstream out_;
  std::string line_;
  std::uintmax_t bytes_ = 0;
  long rows_ = 0;
};

// Why and where a run stopped early, if it did.
struct NonFinite {
  long step = 0;
  double t = 0;
  std::string what;  // which quantity
};

struct SummaryInput {
  const Scenario& sc;
  const RunOptions& ro;
  double duration = 0, dt = 0;
  long steps_planned = 0, steps_run = 0;
  const PlantOptions& plant;
  const TaskLayout& layout;
  const RunStatistics& stats;
  Vec7 q_d = Vec7::Zero();
  Vec7 q_final = Vec7::Zero();  // of the last sample
  std::optional<NonFinite> non_finite;
  const CsvWriter* csv = nullptr;
  double wall_time_s = 0;
  std::optional<NonFinite> bus_fault = {};  // the transport failed at this step (what: why)
  std::optional<NonFinite> plant_limit = {};  // the plant left its physics (runner.cpp)
};
nlohmann::json make_summary(const SummaryInput& in);

// Writes text to file completely or throws OutputError.
void write_text_file(const std::filesystem::path& file, const std::string& text);
// Creates the directory (and its parents) or throws OutputError.
void make_output_dir(const std::filesystem::path& dir);
// sim_host/plot/plot_run.py on a run directory; throws OutputError if it fails.
void run_plots(const std::filesystem::path& run_dir);

// "1.5", "1e-300", "1e+300": short text of a number for messages.
std::string num_text(double v);

// Command-line values (lwrctl-sim, lwrctl-ctrl): the whole text must be the number, finite
// and in [lo, hi] ((lo, hi] with lo_open); else std::invalid_argument naming the option,
// the accepted range and the text given.
double parse_number(const char* opt, const std::string& v, double lo, double hi,
                    bool lo_open = false, const char* unit = "");
unsigned long long parse_count(const char* opt, const std::string& v, unsigned long long lo,
                               unsigned long long hi);

}  // namespace lwrctl::sim
