// Heap allocations per control cycle (issue 11, the one table of scripts/bench): the
// firmware step() and the KDL + dynamic-Eigen reference on the same 1000 closed-loop states
// per case as bench/step, each step() inside an allocation scope of the process-wide
// counter (tests/support/alloc_counter.hpp: every heap entry point of the process).
// Prints per case and implementation the allocations per cycle (mean, max); exits 1 if the
// firmware allocated at all.
#include <cstdio>

#include "alloc_counter.hpp"
#include "step_cases.hpp"

namespace {

using namespace lwrctl::bench;

template <class Stack>
bool run(const char* name, std::uint64_t seed) {
  const std::vector<State> states = closed_loop_states<Stack>(1000, seed);
  fw::Controller<Stack> fwc(mdl::nominal_params());
  if (fwc.configure(case_config<Stack>()) != fw::Status::kOk ||
      fwc.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk)
    return false;
  const ref::Robot robot = ref::load_robot(kParamsPath);
  ref::Controller rc(robot, reference_config(case_config<Stack>()));
  rc.start(dyn(states[0].q), dyn(states[0].qd));
  std::size_t fw_sum = 0, fw_max = 0, ref_sum = 0, ref_max = 0;
  for (const State& s : states) {
    const fw::Input in{s.q, s.qd, s.f, s.dt};
    const Eigen::VectorXd q = dyn(s.q), qd = dyn(s.qd);
    {
      lwrctl::test::AllocationScope scope;
      (void)fwc.step(in);
      fw_sum += scope.allocations();
      fw_max = std::max(fw_max, scope.allocations());
    }
    {
      lwrctl::test::AllocationScope scope;
      (void)rc.step(q, qd, s.f, s.dt);
      ref_sum += scope.allocations();
      ref_max = std::max(ref_max, scope.allocations());
    }
  }
  const double n = static_cast<double>(states.size());
  std::printf("%-8s %-10s %10.1f %10zu\n", name, "firmware", static_cast<double>(fw_sum) / n, fw_max);
  std::printf("%-8s %-10s %10.1f %10zu\n", name, "reference", static_cast<double>(ref_sum) / n, ref_max);
  return fw_sum == 0;
}

}  // namespace

int main() {
  std::printf("heap allocations per control cycle (%s, 1000 closed-loop states per case)\n",
              lwrctl::test::allocation_counter_mechanism());
  std::printf("%-8s %-10s %10s %10s\n", "case", "impl", "mean", "max");
  bool ok = run<fw::CaseI>("CaseI", lwrctl::boards::replay_seed(1));
  ok = run<fw::CaseII>("CaseII", lwrctl::boards::replay_seed(2)) && ok;
  ok = run<fw::CaseIII>("CaseIII", lwrctl::boards::replay_seed(3)) && ok;
  return ok ? 0 : 1;
}
