// Google Benchmark of the HAL's share of one control cycle (docs/performance.md, "HAL per
// cycle"): the JointDrives facade's read() of one cycle of feedback (7 drives x TPDO1 +
// TPDO2, the sensor's two TPDOs, every 20th cycle the 7 heartbeats) and write() of the 7
// RPDOs + SYNC, the whole cycle read + Controller<CaseIII>::step() + write, and step()
// alone, side by side in one run on the same 1000 closed-loop states (hal_replay.hpp).
//
// Every benchmark replays the same complete cycle (fill the master's receive queue,
// read, step, write); only the timed region differs. Filling the queue is the nodes'
// work, so the region is timed by hand (steady_clock around it, UseManualTime) and the
// fill stays outside. One iteration = start() + 1000 cycles; the table at the end gives
// per cycle the median and the mean of the timed region (see Regions), and "timer (empty
// region)" the cost of the two clock reads that every row contains. The run takes several
// times the measured time (the untimed fill and parts of the cycle): about 2 min with 5
// repetitions.
//
//   lwrctl_bench_hal [--benchmark_repetitions=N] [other Google Benchmark flags]
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "hal_replay.hpp"

namespace {

using namespace lwrctl::bench;
using namespace lwrctl::bench::hal_cycle;
using Clock = std::chrono::steady_clock;
using Ctrl = fw::Controller<fw::CaseIII>;

double since(Clock::time_point t0) noexcept {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// The timed regions of one iteration (one per cycle): their sum is the iteration's
// manual time; their median, averaged over the iterations, is the "median_ns" counter.
// The clock is wall time, so a region during which the process was descheduled (a
// shared machine) counts the whole time slice: the mean follows the load, the median
// per cycle does not.
class Regions {
 public:
  explicit Regions(std::size_t n) : d_(n) {}
  void set(std::size_t k, double seconds) noexcept { d_[k] = seconds; }
  // Ends an iteration: its manual time, and its median into the counter's sum.
  void finish(benchmark::State& st) {
    double sum = 0.0;
    for (const double x : d_) sum += x;
    st.SetIterationTime(sum);
    std::nth_element(d_.begin(), d_.begin() + static_cast<std::ptrdiff_t>(d_.size() / 2), d_.end());
    median_sum_ns_ += d_[d_.size() / 2] * 1e9;
  }
  void report(benchmark::State& st) const {
    st.counters["median_ns"] =
        benchmark::Counter(median_sum_ns_, benchmark::Counter::kAvgIterations);
  }

 private:
  std::vector<double> d_;
  double median_sum_ns_{0.0};
};

enum class Timed { kRead, kWrite, kStepInCycle, kCycle };

template <Timed T>
void run_cycle(benchmark::State& st, Replay& r, const std::vector<State>& states) {
  Ctrl ctrl(mdl::nominal_params());
  if (ctrl.configure(case_config<fw::CaseIII>()) != fw::Status::kOk) {
    st.SkipWithError("configure failed");
    return;
  }
  Regions regions(states.size());
  for (auto _ : st) {
    if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) {
      st.SkipWithError("start failed");
      return;
    }
    bool ok = true;
    for (std::size_t k = 0; k < states.size(); ++k) {
      double seconds = 0.0;
      r.fill(k);  // the nodes' part: never timed
      Clock::time_point t0{};
      if constexpr (T == Timed::kRead || T == Timed::kCycle) t0 = Clock::now();
      const hal::Status rs = r.read();
      if constexpr (T == Timed::kRead) seconds += since(t0);
      const fw::Input in = controller_input(r.feedback(), states[k]);
      if constexpr (T == Timed::kStepInCycle) t0 = Clock::now();
      const auto& out = ctrl.step(in);
      if constexpr (T == Timed::kStepInCycle) seconds += since(t0);
      const std::array<double, hal::kJointCount> tau = torque_array(out.tau);
      if constexpr (T == Timed::kWrite) t0 = Clock::now();
      const hal::Status ws = r.write(tau);
      if constexpr (T == Timed::kWrite || T == Timed::kCycle) seconds += since(t0);
      regions.set(k, seconds);
      ok = ok && rs == hal::Status::kOk && ws == hal::Status::kOk && r.cycle_ok();
    }
    if (!ok) {
      st.SkipWithError("a replayed cycle failed (not kOk, stale feedback or left kActive)");
      return;
    }
    regions.finish(st);
  }
  regions.report(st);
}

// step() alone on the inputs the replay decodes (collected once, untimed), timed the
// same way, with no HAL work between the calls.
void run_step_alone(benchmark::State& st, const std::vector<fw::Input>& inputs,
                    const std::vector<State>& states) {
  Ctrl ctrl(mdl::nominal_params());
  if (ctrl.configure(case_config<fw::CaseIII>()) != fw::Status::kOk) {
    st.SkipWithError("configure failed");
    return;
  }
  Regions regions(inputs.size());
  for (auto _ : st) {
    if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) {
      st.SkipWithError("start failed");
      return;
    }
    for (std::size_t k = 0; k < inputs.size(); ++k) {
      const Clock::time_point t0 = Clock::now();
      const auto& out = ctrl.step(inputs[k]);
      benchmark::DoNotOptimize(out.tau.data());
      benchmark::ClobberMemory();
      regions.set(k, since(t0));
    }
    regions.finish(st);
  }
  regions.report(st);
}

// The two clock reads around an empty region, as many per iteration as the others have
// cycles (in a tight loop: the replay would only make the iteration slow).
void run_timer(benchmark::State& st) {
  Regions regions(static_cast<std::size_t>(kStates));
  for (auto _ : st) {
    for (std::size_t k = 0; k < static_cast<std::size_t>(kStates); ++k) {
      const Clock::time_point t0 = Clock::now();
      regions.set(k, since(t0));
    }
    regions.finish(st);
  }
  regions.report(st);
}

// Console output as usual, plus two per-cycle figures of every benchmark for the final
// table: the mean (manual time / cycles) and the median region ("median_ns"), each the
// median over repetitions (or of the single runs without repetitions).
class TableReporter : public benchmark::ConsoleReporter {
 public:
  TableReporter() : ConsoleReporter(isatty(fileno(stdout)) ? OO_Defaults : OO_Tabular) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.error_occurred || r.iterations == 0) continue;
      // Manual time: the real time of the run is the sum of the timed regions.
      const double mean =
          r.GetAdjustedRealTime() / benchmark::GetTimeUnitMultiplier(r.time_unit) / kStates * 1e9;
      const auto c = r.counters.find("median_ns");
      const double median = c != r.counters.end() ? c->second.value : 0.0;
      const std::string& key = r.run_name.function_name;
      if (r.run_type == Run::RT_Aggregate) {
        if (r.aggregate_name == "median") aggregate[key] = {mean, median};
      } else {
        single[key].push_back({mean, median});
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
  struct PerCycle {
    double mean_ns{0.0}, median_ns{0.0};
  };
  [[nodiscard]] bool per_cycle(const std::string& key, PerCycle& out) const {
    if (const auto m = aggregate.find(key); m != aggregate.end()) {
      out = m->second;
      return true;
    }
    const auto s = single.find(key);
    if (s == single.end() || s->second.empty()) return false;
    std::vector<double> mean, median;
    for (const PerCycle& p : s->second) {
      mean.push_back(p.mean_ns);
      median.push_back(p.median_ns);
    }
    std::sort(mean.begin(), mean.end());
    std::sort(median.begin(), median.end());
    out = {mean[mean.size() / 2], median[median.size() / 2]};
    return true;
  }

 private:
  std::map<std::string, PerCycle> aggregate;
  std::map<std::string, std::vector<PerCycle>> single;
};

}  // namespace

int main(int argc, char** argv) {
  const std::vector<State> states = closed_loop_states<fw::CaseIII>(kStates, kStatesSeed);
  static Replay replay;  // large (recording + bus): not on the stack
  std::string why;
  if (!replay.setup(states, why)) {
    std::fprintf(stderr, "HAL replay set-up failed: %s\n", why.c_str());
    return 1;
  }
  // One untimed pass: the decoded inputs of step() alone, and a check that the replay
  // decodes the recorded states (encoder quantization only).
  std::vector<fw::Input> inputs;
  double max_dq = 0.0;
  std::size_t frames = 0;
  for (std::size_t k = 0; k < states.size(); ++k) {
    replay.fill(k);
    if (replay.read() != hal::Status::kOk || !replay.cycle_ok()) {
      std::fprintf(stderr, "replayed cycle %zu failed\n", k);
      return 1;
    }
    inputs.push_back(controller_input(replay.feedback(), states[k]));
    max_dq = std::max(max_dq, (inputs.back().q - states[k].q).cwiseAbs().maxCoeff());
    frames += replay.recorded(k).count;
    if (replay.write(torque_array(mdl::Vec7::Zero())) != hal::Status::kOk) return 1;
  }
  if (max_dq > 1e-5) {
    std::fprintf(stderr, "decoded positions differ from the states by %g rad\n", max_dq);
    return 1;
  }

  const auto reg = [](const char* name, auto fn) {
    benchmark::RegisterBenchmark(name, fn)->UseManualTime();
  };
  reg("hal/read", [&](benchmark::State& st) { run_cycle<Timed::kRead>(st, replay, states); });
  reg("hal/write", [&](benchmark::State& st) { run_cycle<Timed::kWrite>(st, replay, states); });
  reg("cycle/step",
      [&](benchmark::State& st) { run_cycle<Timed::kStepInCycle>(st, replay, states); });
  reg("cycle/read+step+write",
      [&](benchmark::State& st) { run_cycle<Timed::kCycle>(st, replay, states); });
  reg("step/alone", [&](benchmark::State& st) { run_step_alone(st, inputs, states); });
  reg("timer/empty", run_timer);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  std::printf(
      "\nper control cycle (timed region, median over repetitions; Case III, %d replayed cycles, "
      "%.1f frames received per cycle)\n",
      kStates, static_cast<double>(frames) / static_cast<double>(states.size()));
  TableReporter::PerCycle alone{};
  const bool have_alone = reporter.per_cycle("step/alone", alone);
  std::printf("%-26s %12s %12s %12s %12s\n", "part", "median [ns]", "/ alone", "mean [ns]",
              "/ alone");
  const std::pair<const char*, const char*> rows[] = {
      {"hal/read", "HAL read()"},
      {"hal/write", "HAL write()"},
      {"cycle/step", "step() inside the cycle"},
      {"cycle/read+step+write", "read + step + write"},
      {"step/alone", "step() alone"},
      {"timer/empty", "timer (empty region)"},
  };
  for (const auto& [key, label] : rows) {
    TableReporter::PerCycle p{};
    if (!reporter.per_cycle(key, p)) continue;
    const double a_med = have_alone ? alone.median_ns : 0.0,
                 a_mean = have_alone ? alone.mean_ns : 0.0;
    std::printf("%-26s %12.1f %12.3f %12.1f %12.3f\n", label, p.median_ns,
                a_med > 0.0 ? p.median_ns / a_med : 0.0, p.mean_ns,
                a_mean > 0.0 ? p.mean_ns / a_mean : 0.0);
  }
  return 0;
}
