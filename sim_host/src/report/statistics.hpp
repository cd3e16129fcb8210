#pragma once
// Error statistics of a run over named time windows, the force-task timing and the
// safety events. Everything here comes from samples: a window without samples has
// n = 0 and no rms/max (reported as null / "no data", never as 0 error).
#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "plant/ground_truth.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "lwrctl/sim/transport.hpp"

namespace lwrctl::sim {

// A named time window (one or more segments [a, b)) over which errors are summarized.
struct Window {
  std::string name;
  std::vector<std::pair<double, double>> seg;
  [[nodiscard]] bool contains(double t) const {
    for (const auto& [a, b] : seg)
      if (t >= a && t < b) return true;
    return false;
  }
};

// Scenario intervals, each followed by its recovery window "X+" (until the next
// interval starts or the run ends); "X.hold": the constant part of the pushes in X,
// 0.3 s after the ramp-up until the ramp-down (the paper's "constant interaction");
// "all.hold", "pushes", "after" and "all".
std::vector<Window> make_windows(const Scenario& s, double duration);

struct Stat {
  double sum_sq = 0, max = 0;
  // The same sum with every sample scaled by 2^-600 (exact for normal numbers): the
  // RMS of finite samples up to 1.8e308 stays finite when their squares overflow sum_sq.
  double sum_sq_scaled = 0;
  long n = 0;
  void add(double v) {
    sum_sq += v * v;
    const double s = std::ldexp(v, -kScaleExp);
    sum_sq_scaled += s * s;
    max = std::max(max, std::abs(v));
    ++n;
  }
  [[nodiscard]] std::optional<double> rms() const;
  [[nodiscard]] std::optional<double> maximum() const;
  static constexpr int kScaleExp = 600;
};

// Timing of one force task (eq. 23): settle = first time (before the first push) from
// which |f~| stays within 0.1 N, once the tip touched something.
struct ForceTrack {
  std::size_t task = 0;
  double f_d = 0;
  std::optional<double> settle_time;
  std::optional<double> final_error;  // f~ of the last recorded cycle
};

// The largest true joint speed relative to its limit, max_j |qd_j| / qd_max_j.
struct PeakVelocity {
  double ratio = 0;
  int joint = 0;  // 1..7
  double t = 0;
};

struct EventCount {
  long cycles = 0;
  double first_time = 0;
};

class RunStatistics {
 public:
  RunStatistics(std::vector<Window> windows, const TaskLayout& layout, double first_push, Vec7 q_d);
  // Adds one cycle. Returns nullptr, or (adding nothing) what is not finite among the
  // derived samples (e.g. |estimate - true| when the difference overflows).
  [[nodiscard]] const char* add(double t, const TruthSample& truth, const ControllerReply& out);

  [[nodiscard]] const std::vector<Window>& windows() const { return windows_; }
  // [task][window]
  [[nodiscard]] const std::vector<std::vector<Stat>>& task() const { return task_; }
  [[nodiscard]] const std::vector<Stat>& observer_error() const { return obs_err_; }
  [[nodiscard]] const std::vector<Stat>& observer_true() const { return obs_true_; }
  [[nodiscard]] const std::vector<Stat>& contact_torque() const { return contact_tau_; }
  [[nodiscard]] const std::vector<Stat>& q_deviation() const { return q_dev_; }
  [[nodiscard]] const std::vector<ForceTrack>& force() const { return force_; }
  [[nodiscard]] std::optional<double> contact_time() const { return contact_time_; }
  // Firmware flags by name (cycles and first time), mode changes (t, mode).
  [[nodiscard]] const std::map<std::string, EventCount>& flags() const { return flags_; }
  [[nodiscard]] const std::vector<std::pair<double, firmware::Mode>>& mode_changes() const {
    return mode_changes_;
  }
  [[nodiscard]] const std::optional<EventCount>& safe_hold() const { return safe_hold_; }
  [[nodiscard]] const std::optional<EventCount>& fallback() const { return fallback_; }
  [[nodiscard]] long samples() const { return samples_; }
  // The joint velocity limits the peak is measured against (the robot's qd_max).
  void set_velocity_limits(const Vec7& qd_max) { qd_max_ = qd_max; }
  [[nodiscard]] const std::optional<PeakVelocity>& peak_velocity() const { return peak_qd_; }
  // True joint positions of the last sample (nullopt before the first).
  [[nodiscard]] const std::optional<Vec7>& last_q() const { return last_q_; }

 private:
  std::vector<Window> windows_;
  bool has_force_;
  double first_push_;
  Vec7 q_d_;
  std::vector<std::vector<Stat>> task_;
  std::vector<Stat> obs_err_, obs_true_, contact_tau_, q_dev_;
  std::vector<ForceTrack> force_;
  std::optional<double> contact_time_;
  std::map<std::string, EventCount> flags_;
  std::vector<std::pair<double, firmware::Mode>> mode_changes_;
  firmware::Mode last_mode_ = firmware::Mode::kNotStarted;
  std::optional<EventCount> safe_hold_, fallback_;
  long samples_ = 0;
  std::optional<Vec7> last_q_;
  std::optional<Vec7> qd_max_;
  std::optional<PeakVelocity> peak_qd_;
};

// Names used in summary.json.
const char* mode_name(firmware::Mode m);
const char* flag_name(firmware::Flag f);

}  // namespace lwrctl::sim
