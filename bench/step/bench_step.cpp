// Google Benchmark of one control cycle: the firmware Controller<Case>::step() and the
// KDL / dynamic-Eigen reference (bench/step/reference) of the same law, side by side on
// the same 1000 states per case (a seeded 1 s closed-loop run, step_cases.hpp). One
// benchmark iteration = start() + 1000 cycles; the "cycle" counter is the time per cycle.
// At the end a table prints both per-cycle CPU times and their ratio.
//
//   lwrctl_bench_step [--benchmark_repetitions=N] [other Google Benchmark flags]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <unistd.h>
#include <string>
#include <vector>

#include "step_cases.hpp"

namespace {

using namespace lwrctl::bench;

constexpr int kStates = 1000;

template <class Stack>
void run_firmware(benchmark::State& st, const std::vector<State>& states) {
  fw::Controller<Stack> ctrl(mdl::nominal_params());
  if (ctrl.configure(case_config<Stack>()) != fw::Status::kOk) {
    st.SkipWithError("configure failed");
    return;
  }
  for (auto _ : st) {
    if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) {
      st.SkipWithError("start failed");
      return;
    }
    for (const State& s : states) {
      const auto& out = ctrl.step({s.q, s.qd, s.f, s.dt});
      benchmark::DoNotOptimize(out.tau.data());
      benchmark::ClobberMemory();
    }
  }
  st.counters["cycle"] = benchmark::Counter(static_cast<double>(states.size()),
                                            benchmark::Counter::kIsIterationInvariantRate |
                                                benchmark::Counter::kInvert);
}

template <class Stack>
void run_reference(benchmark::State& st, const std::vector<State>& states,
                   const ref::Robot& robot) {
  // Inputs converted to dynamic vectors once, outside the timing, as a ROS node would
  // receive them (sensor_msgs arrays).
  std::vector<Eigen::VectorXd> q, qd;
  for (const State& s : states) {
    q.push_back(dyn(s.q));
    qd.push_back(dyn(s.qd));
  }
  ref::Controller ctrl(robot, reference_config(case_config<Stack>()));
  for (auto _ : st) {
    ctrl.start(q[0], qd[0]);
    for (std::size_t k = 0; k < states.size(); ++k) {
      const auto& out = ctrl.step(q[k], qd[k], states[k].f, states[k].dt);
      benchmark::DoNotOptimize(out.tau.data());
      benchmark::ClobberMemory();
    }
  }
  st.counters["cycle"] = benchmark::Counter(static_cast<double>(states.size()),
                                            benchmark::Counter::kIsIterationInvariantRate |
                                                benchmark::Counter::kInvert);
}

// Console output as usual, plus the per-cycle CPU time of every benchmark for the final
// table: the median over repetitions (also with --benchmark_report_aggregates_only), or
// the single run without repetitions.
class TableReporter : public benchmark::ConsoleReporter {
 public:
  // Colours only on a terminal (the console reporter passed to RunSpecifiedBenchmarks does
  // not see --benchmark_color).
  TableReporter() : ConsoleReporter(isatty(fileno(stdout)) ? OO_Defaults : OO_Tabular) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.error_occurred || r.iterations == 0) continue;
      const double ns = r.GetAdjustedCPUTime() / benchmark::GetTimeUnitMultiplier(r.time_unit) /
                        kStates * 1e9;
      const std::string& key = r.run_name.function_name;
      if (r.run_type == Run::RT_Aggregate) {
        if (r.aggregate_name == "median") median_ns[key] = ns;
      } else {
        single_ns[key].push_back(ns);
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
  [[nodiscard]] bool per_cycle(const std::string& key, double& ns) const {
    if (const auto m = median_ns.find(key); m != median_ns.end()) {
      ns = m->second;
      return true;
    }
    const auto s = single_ns.find(key);
    if (s == single_ns.end() || s->second.empty()) return false;
    std::vector<double> v = s->second;
    std::sort(v.begin(), v.end());
    ns = v[v.size() / 2];
    return true;
  }

 private:
  std::map<std::string, double> median_ns;
  std::map<std::string, std::vector<double>> single_ns;
};

}  // namespace

int main(int argc, char** argv) {
  const ref::Robot robot = ref::load_robot(kParamsPath);
  const std::vector<State> s1 = closed_loop_states<fw::CaseI>(kStates, 21);
  const std::vector<State> s2 = closed_loop_states<fw::CaseII>(kStates, 22);
  const std::vector<State> s3 = closed_loop_states<fw::CaseIII>(kStates, 23);
  if (s1.size() != kStates || s2.size() != kStates || s3.size() != kStates) {
    std::fprintf(stderr, "closed-loop state generation failed\n");
    return 1;
  }
  benchmark::RegisterBenchmark("firmware/CaseI", [&](benchmark::State& st) { run_firmware<fw::CaseI>(st, s1); });
  benchmark::RegisterBenchmark("reference/CaseI", [&](benchmark::State& st) { run_reference<fw::CaseI>(st, s1, robot); });
  benchmark::RegisterBenchmark("firmware/CaseII", [&](benchmark::State& st) { run_firmware<fw::CaseII>(st, s2); });
  benchmark::RegisterBenchmark("reference/CaseII", [&](benchmark::State& st) { run_reference<fw::CaseII>(st, s2, robot); });
  benchmark::RegisterBenchmark("firmware/CaseIII", [&](benchmark::State& st) { run_firmware<fw::CaseIII>(st, s3); });
  benchmark::RegisterBenchmark("reference/CaseIII", [&](benchmark::State& st) { run_reference<fw::CaseIII>(st, s3, robot); });
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  std::printf("\nper control cycle (CPU time, median over repetitions, %d closed-loop states per case)\n",
              kStates);
  std::printf("%-8s %16s %16s %8s\n", "case", "firmware [us]", "reference [us]", "ratio");
  for (const char* c : {"CaseI", "CaseII", "CaseIII"}) {
    double f = 0.0, r = 0.0;
    if (!reporter.per_cycle(std::string("firmware/") + c, f) ||
        !reporter.per_cycle(std::string("reference/") + c, r))
      continue;
    std::printf("%-8s %16.3f %16.3f %8.1f\n", c, f * 1e-3, r * 1e-3, r / f);
  }
  return 0;
}
