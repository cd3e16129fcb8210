#pragma once
// The paper's scenarios shortened for the test suite: the same tasks and pushes, with
// two 1.3 s pushes (A: far from the tasks, B: at the wrist point) after the start
// interval (1.5 s for Case I, to make contact first; 0.5 s otherwise).
#include <string>

#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/scenario.hpp"

namespace lwrctl::sim::test {

inline Scenario shortened(const std::string& name) {
  Scenario s = load_scenario(scenario_path(name));
  const double t0 = s.stack == StackKind::kCaseI ? 1.5 : 0.5;  // Case I: contact first
  Push a = s.pushes.at(0), b = s.pushes.at(1);  // A: far from the tasks, B: at the wrist point
  a.t_start = t0;
  a.t_end = t0 + 1.3;
  a.ramp = 0.3;
  b.t_start = t0 + 1.6;
  b.t_end = t0 + 2.9;
  b.ramp = 0.3;
  s.pushes = {a, b};
  s.intervals = {{"I", 0.0, t0}, {"A", a.t_start, a.t_end}, {"B", b.t_start, b.t_end}};
  s.duration = t0 + 3.4;
  return s;
}

}  // namespace lwrctl::sim::test
