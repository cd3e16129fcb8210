// Outputs of step() on a fixed set of closed-loop states, for comparing two builds of the
// firmware (scripts/bench: HEAD against the baseline commit, issue 23's "every output
// equals today's to 1e-12 relative").
//   lwrctl_step_outputs states CASE N FILE     write N closed-loop states of CASE (1-3)
//   lwrctl_step_outputs replay CASE FILE OUT   step a fresh controller through FILE's
//                                              states, writing every output per cycle
//   lwrctl_step_outputs compare A B            max relative difference per output
// The states come from one build and are replayed by both, so the comparison sees the
// same inputs (the closed loop itself would amplify any rounding difference).
// Relative difference of an output vector: max_j |a_j - b_j| / max(1, max_j |b_j|), the
// measure of bench/step (rel_diff).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "step_cases.hpp"

namespace {

using namespace lwrctl::bench;

template <class Stack>
int write_states(int n, const char* file) {
  const std::vector<State> states = closed_loop_states<Stack>(n, 1);
  std::FILE* f = std::fopen(file, "w");
  if (f == nullptr || static_cast<int>(states.size()) != n) return 1;
  for (const State& s : states) {
    for (int j = 0; j < 7; ++j) std::fprintf(f, "%.17g %.17g ", s.q(j), s.qd(j));
    std::fprintf(f, "%.17g %.17g %.17g %.17g\n", s.f(0), s.f(1), s.f(2), s.dt);
  }
  return std::fclose(f) == 0 ? 0 : 1;
}

void put(std::FILE* f, const char* name, const double* v, int n) {
  std::fprintf(f, "%s", name);
  for (int i = 0; i < n; ++i) std::fprintf(f, " %.17g", v[i]);
  std::fprintf(f, "\n");
}

template <class Stack>
int replay(const char* file, const char* out_file) {
  std::ifstream in(file);
  std::vector<State> states;
  State s{};
  while (true) {
    for (int j = 0; j < 7; ++j) in >> s.q(j) >> s.qd(j);
    in >> s.f(0) >> s.f(1) >> s.f(2) >> s.dt;
    if (!in) break;
    states.push_back(s);
  }
  if (states.empty()) return 1;
  fw::Controller<Stack> ctrl(mdl::nominal_params());
  if (ctrl.configure(case_config<Stack>()) != fw::Status::kOk) return 1;
  if (ctrl.start(states[0].q, states[0].qd, states[0].f) != fw::Status::kOk) return 1;
  std::FILE* f = std::fopen(out_file, "w");
  if (f == nullptr) return 1;
  for (const State& x : states) {
    const auto& o = ctrl.step({x.q, x.qd, x.f, x.dt});
    std::fprintf(f, "cycle\n");
    put(f, "tau", o.tau.data(), 7);
    put(f, "tau_command", o.tau_command.data(), 7);
    put(f, "residual", o.residual.data(), 7);
    for (std::size_t t = 0; t < o.task_error.size(); ++t) {
      put(f, ("task_error" + std::to_string(t)).c_str(), o.task_error[t].data(), 3);
      put(f, ("task_velocity" + std::to_string(t)).c_str(), o.task_velocity[t].data(), 3);
    }
    put(f, "null_space_error", o.null_space_error.data(), 7);
    put(f, "singularity_measure", o.singularity_measure.data(),
        static_cast<int>(o.singularity_measure.size()));
    put(f, "null_space_gain_scale", &o.null_space_gain_scale, 1);
    const double misc[] = {o.force_error, o.force_integral, o.fallback_blend,
                           static_cast<double>(o.mode), static_cast<double>(o.status.bits)};
    put(f, "force_error,force_integral,fallback_blend,mode,status", misc, 5);
  }
  return std::fclose(f) == 0 ? 0 : 1;
}

int compare(const char* a_file, const char* b_file) {
  std::ifstream a(a_file), b(b_file);
  std::string la, lb;
  std::map<std::string, double> worst;
  long lines = 0;
  while (std::getline(a, la)) {
    if (!std::getline(b, lb)) return 2;
    std::istringstream sa(la), sb(lb);
    std::string na, nb;
    sa >> na;
    sb >> nb;
    if (na != nb) return 2;
    std::vector<double> va, vb;
    for (double v; sa >> v;) va.push_back(v);
    for (double v; sb >> v;) vb.push_back(v);
    if (va.size() != vb.size()) return 2;
    double scale = 1.0, diff = 0.0;
    for (std::size_t i = 0; i < va.size(); ++i) {
      scale = std::max(scale, std::abs(vb[i]));
      diff = std::max(diff, std::abs(va[i] - vb[i]));
    }
    if (na.rfind("task_error", 0) == 0 || na.rfind("task_velocity", 0) == 0)
      na = na.substr(0, na.find_first_of("0123456789"));
    worst[na] = std::max(worst[na], diff / scale);
    ++lines;
  }
  if (std::getline(b, lb)) return 2;
  double all = 0.0;
  for (const auto& [name, w] : worst) {
    if (name == "cycle") continue;
    std::printf("  %-52s %.2e\n", name.c_str(), w);
    all = std::max(all, w);
  }
  std::printf("  %-52s %.2e  (%ld lines)\n", "max over every output", all, lines);
  return 0;
}

template <class F>
int by_case(int c, F&& f) {
  switch (c) {
    case 1:
      return f(fw::CaseI{});
    case 2:
      return f(fw::CaseII{});
    case 3:
      return f(fw::CaseIII{});
    default:
      return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 5 && std::strcmp(argv[1], "states") == 0)
    return by_case(std::atoi(argv[2]),
                   [&](auto s) { return write_states<decltype(s)>(std::atoi(argv[3]), argv[4]); });
  if (argc == 5 && std::strcmp(argv[1], "replay") == 0)
    return by_case(std::atoi(argv[2]),
                   [&](auto s) { return replay<decltype(s)>(argv[3], argv[4]); });
  if (argc == 4 && std::strcmp(argv[1], "compare") == 0) return compare(argv[2], argv[3]);
  std::fprintf(
      stderr,
      "usage: lwrctl_step_outputs states CASE N FILE | replay CASE FILE OUT | compare A B\n");
  return 1;
}
