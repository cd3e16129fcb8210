// Google Benchmark of one control cycle: the firmware Controller<Case>::step() and the
// KDL / dynamic-Eigen reference (bench/step/reference) of the same law, side by side on
// the same 1000 states per case (a seeded 1 s closed-loop run, step_cases.hpp). One
// benchmark iteration = start() + 1000 cycles; the "cycle" counter is the time per cycle.
// At the end a table prints both per-cycle CPU times and their ratio (min over repetitions).
//
//   lwrctl_bench_step [--benchmark_repetitions=N] [other Google Benchmark flags]
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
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

// Console output as usual, plus the per-cycle CPU time of every run for the final table.
class TableReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type != Run::RT_Iteration || r.error_occurred || r.iterations == 0) continue;
      const double ns = r.cpu_accumulated_time / static_cast<double>(r.iterations) / kStates * 1e9;
      const std::string name = r.benchmark_name();
      const std::string key = name.substr(0, name.find_first_of(":/", name.find('/') + 1));
      auto it = per_cycle_ns.find(key);
      if (it == per_cycle_ns.end() || ns < it->second) per_cycle_ns[key] = ns;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  std::map<std::string, double> per_cycle_ns;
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

  std::printf("\nper control cycle (CPU time, min over repetitions, 1000 closed-loop states per case)\n");
  std::printf("%-8s %16s %16s %8s\n", "case", "firmware [us]", "reference [us]", "ratio");
  for (const char* c : {"CaseI", "CaseII", "CaseIII"}) {
    const auto f = reporter.per_cycle_ns.find(std::string("firmware/") + c);
    const auto r = reporter.per_cycle_ns.find(std::string("reference/") + c);
    if (f == reporter.per_cycle_ns.end() || r == reporter.per_cycle_ns.end()) continue;
    std::printf("%-8s %16.3f %16.3f %8.1f\n", c, f->second * 1e-3, r->second * 1e-3, r->second / f->second);
  }
  return 0;
}
