#include "report/statistics.hpp"

#include <algorithm>
#include <cmath>

namespace lwrctl::sim {

namespace fw = lwrctl::firmware;

namespace {

constexpr double kHoldSettle = 0.3;

struct FlagInfo {
  fw::Flag flag;
  const char* name;
};
// The flags recorded as safety events (not kNotStarted, kObserverCompensationOff).
constexpr FlagInfo kFlags[] = {
    {fw::Flag::kInputNonFinite, "input_non_finite"},
    {fw::Flag::kInputOutOfRange, "input_out_of_range"},
    {fw::Flag::kTorqueSaturated, "torque_saturated"},
    {fw::Flag::kJointLimit, "joint_limit"},
    {fw::Flag::kVelocityLimit, "velocity_limit"},
    {fw::Flag::kSingular, "singular_dls"},
    {fw::Flag::kBasisSvd, "svd_basis"},
    {fw::Flag::kExternalTorqueHigh, "external_torque_high"},
    {fw::Flag::kFallback, "fallback_joint_impedance"},
    {fw::Flag::kForceIntegralClamped, "force_integral_clamped"},
    {fw::Flag::kVelocityGlitch, "velocity_glitch"},
    {fw::Flag::kPositionGlitch, "position_glitch"},
    {fw::Flag::kVelocityInconsistent, "velocity_inconsistent"},
    {fw::Flag::kStaleData, "stale_data"},
    {fw::Flag::kFaultLatched, "fault_latched"},
    {fw::Flag::kContact, "contact"},
    {fw::Flag::kCollision, "collision"},
};

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() > tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

void count(std::optional<EventCount>& e, double t) {
  if (!e) e = EventCount{0, t};
  ++e->cycles;
}

}  // namespace

const char* mode_name(fw::Mode m) {
  switch (m) {
    case fw::Mode::kNotStarted:
      return "not_started";
    case fw::Mode::kTasks:
      return "tasks";
    case fw::Mode::kToImpedance:
      return "to_impedance";
    case fw::Mode::kImpedance:
      return "impedance";
    case fw::Mode::kToTasks:
      return "to_tasks";
    case fw::Mode::kSafeHold:
      return "safe_hold";
    case fw::Mode::kHoldTorque:
      return "hold_torque";
    case fw::Mode::kFault:
      return "fault";
    case fw::Mode::kCollisionReaction:
      return "collision_reaction";
  }
  return "?";
}

const char* flag_name(fw::Flag f) {
  for (const FlagInfo& i : kFlags)
    if (i.flag == f) return i.name;
  return "?";
}

std::vector<Window> make_windows(const Scenario& s, double duration) {
  std::vector<Interval> iv = s.intervals;
  std::sort(iv.begin(), iv.end(),
            [](const Interval& a, const Interval& b) { return a.start < b.start; });
  std::vector<Window> w;
  for (std::size_t i = 0; i < iv.size(); ++i) {
    w.push_back({iv[i].name, {{iv[i].start, std::min(iv[i].end, duration)}}});
    Window hold{iv[i].name + ".hold", {}};
    for (const Push& p : s.pushes)
      if (p.interval == iv[i].name && p.t_end - p.ramp > p.t_start + p.ramp + kHoldSettle)
        hold.seg.push_back({p.t_start + p.ramp + kHoldSettle, p.t_end - p.ramp});
    if (!hold.seg.empty()) w.push_back(hold);
    const double next = i + 1 < iv.size() ? iv[i + 1].start : duration;
    if (next > iv[i].end + 1e-9) w.push_back({iv[i].name + "+", {{iv[i].end, next}}});
  }
  // "pushes": every push interval (ramps included), i.e. all intervals except I.
  Window pushes{"pushes", {}};
  for (const Interval& x : iv)
    if (x.name != "I") pushes.seg.push_back({x.start, std::min(x.end, duration)});
  Window all_hold{"all.hold", {}};
  for (const Window& x : w)
    if (ends_with(x.name, ".hold"))
      all_hold.seg.insert(all_hold.seg.end(), x.seg.begin(), x.seg.end());
  if (!all_hold.seg.empty()) w.push_back(all_hold);
  if (!pushes.seg.empty()) w.push_back(pushes);
  // "after": the recovery windows after the pushes (not after the initial interval I).
  Window after{"after", {}};
  for (const Window& x : w)
    if (x.name.size() > 1 && x.name.back() == '+' && x.name != "I+")
      after.seg.insert(after.seg.end(), x.seg.begin(), x.seg.end());
  if (!after.seg.empty()) w.push_back(after);
  w.push_back({"all", {{0.0, duration}}});
  return w;
}

std::optional<double> Stat::rms() const {
  if (n == 0) return std::nullopt;
  if (std::isfinite(sum_sq)) return std::sqrt(sum_sq / static_cast<double>(n));
  return std::ldexp(std::sqrt(sum_sq_scaled / static_cast<double>(n)), kScaleExp);
}
std::optional<double> Stat::maximum() const {
  if (n == 0) return std::nullopt;
  return max;
}

RunStatistics::RunStatistics(std::vector<Window> windows, const TaskLayout& layout,
                             double first_push, Vec7 q_d)
    : windows_(std::move(windows)),
      has_force_(layout.has_force_task()),
      first_push_(first_push),
      q_d_(std::move(q_d)),
      task_(layout.size(), std::vector<Stat>(windows_.size())),
      obs_err_(windows_.size()),
      obs_true_(windows_.size()),
      contact_tau_(windows_.size()),
      q_dev_(windows_.size()) {
  for (std::size_t i = 0; i < layout.size(); ++i)
    if (layout.specs[i].kind == fw::TaskKind::kForce)
      force_.push_back({i, layout.targets[i].f_d, {}, {}});
}

const char* RunStatistics::add(double t, const TruthSample& truth, const ControllerReply& out) {
  const double obs_e = safe_norm(Vec7(out.tau_ext_estimate - truth.tau_ext));
  const double obs_true = safe_norm(truth.tau_ext);
  const double q_dev = safe_norm(Vec7(truth.q - q_d_));
  const double f_tip = safe_norm(truth.f_tip);
  if (!std::isfinite(obs_e)) return "observer error |tau_ext estimate - true tau_ext|";
  if (!std::isfinite(obs_true) || !std::isfinite(f_tip))
    return "norm of the true tau_ext or tip force";
  if (!std::isfinite(q_dev)) return "null-space deviation |q - q_d|";
  ++samples_;
  last_q_ = truth.q;
  if (qd_max_) {
    for (int j = 0; j < 7; ++j) {
      const double ratio = std::abs(truth.qd[j]) / (*qd_max_)[j];
      if (!peak_qd_ || ratio > peak_qd_->ratio) peak_qd_ = PeakVelocity{ratio, j + 1, t};
    }
  }
  for (ForceTrack& f : force_) f.final_error = truth.task_error[f.task][0];
  if (has_force_) {
    if (!contact_time_ && f_tip > 0.01) contact_time_ = t;
    if (t < first_push_) {
      for (ForceTrack& f : force_) {
        if (std::abs(*f.final_error) > 0.1)
          f.settle_time.reset();
        else if (!f.settle_time && contact_time_)
          f.settle_time = t;
      }
    }
  }
  for (std::size_t w = 0; w < windows_.size(); ++w) {
    if (!windows_[w].contains(t)) continue;
    for (std::size_t i = 0; i < task_.size(); ++i) task_[i][w].add(truth.task_error_norm[i]);
    obs_err_[w].add(obs_e);
    obs_true_[w].add(obs_true);
    contact_tau_[w].add(truth.contact_torque);
    q_dev_[w].add(q_dev);
  }
  for (const FlagInfo& f : kFlags) {
    if (!out.status.has(f.flag)) continue;
    ++flags_.try_emplace(f.name, EventCount{0, t}).first->second.cycles;
  }
  if (out.mode != last_mode_) {
    mode_changes_.emplace_back(t, out.mode);
    last_mode_ = out.mode;
  }
  // The latched fault holds the arm like the safe hold (and needs clear_fault()).
  if (out.mode == fw::Mode::kSafeHold || out.mode == fw::Mode::kFault) count(safe_hold_, t);
  if (out.status.has(fw::Flag::kFallback)) count(fallback_, t);
  return nullptr;
}

}  // namespace lwrctl::sim
