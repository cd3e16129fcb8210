// lwrctl_bench_model: each generated model quantity and the same quantity from Orocos KDL
// (built from the same model/lwr4.json), side by side on the same seeded random states,
// followed by a table of the KDL / generated time ratios.
//   lwrctl_bench_model [google benchmark flags, e.g. --benchmark_min_time=0.2]
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <unistd.h>
#include <map>
#include <string>
#include <vector>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/chainjnttojacdotsolver.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarrayvel.hpp>

#include "kdl_reference.hpp"
#include "lwr4_gen.hpp"
#include "lwrctl/model/gen_state.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "lwrctl/model/sincos.hpp"

namespace {

using lwrctl::model::Frame;
using lwrctl::model::Mat67;
using lwrctl::model::Vec3;
using lwrctl::model::Vec6;
using lwrctl::model::Vec7;
namespace model = lwrctl::model;
namespace test = lwrctl::test;

constexpr std::size_t kNumStates = 1024;  // power of two: cheap wrap-around

struct Fixture {
  Fixture()
      : kdl(test::load_kdl_model(test::model_params_path())),
        params(model::nominal_params()),
        dyn(kdl.chain, kdl.gravity),
        fk(kdl.chain),
        jac_tool(kdl.chain_tool),
        jac_wrist(kdl.chain_wrist),
        jdot_tool(kdl.chain_tool),
        jdot_wrist(kdl.chain_wrist),
        id(kdl.chain, kdl.gravity) {
    test::StateSampler sampler(kdl, 42);
    for (std::size_t i = 0; i < kNumStates; ++i) {
      states.push_back(sampler.next());
      KdlState k{KDL::JntArray(7), KDL::JntArray(7), KDL::JntArray(7), KDL::JntArray(5), KDL::JntArray(5)};
      for (unsigned j = 0; j < 7; ++j) {
        k.q(j) = states.back().q(j);
        k.qd(j) = states.back().qd(j);
        k.qdd(j) = states.back().qdd(j);
      }
      for (unsigned j = 0; j < 5; ++j) {
        k.q5(j) = k.q(j);
        k.qd5(j) = k.qd(j);
      }
      kdl_states.push_back(k);
    }
  }
  struct KdlState {
    KDL::JntArray q, qd, qdd, q5, qd5;
  };
  test::KdlModel kdl;
  model::Params params;
  std::vector<test::State> states;
  std::vector<KdlState> kdl_states;
  KDL::ChainDynParam dyn;
  KDL::ChainFkSolverPos_recursive fk;
  KDL::ChainJntToJacSolver jac_tool, jac_wrist;
  KDL::ChainJntToJacDotSolver jdot_tool, jdot_wrist;
  KDL::ChainIdSolver_RNE id;
};

Fixture& fx() {
  static Fixture f;
  return f;
}

// The facade's branch-free sincos (what update_kinematics/update_dynamics do first).
void sincos(model::Workspace& ws, const Vec7& q) {
  for (Eigen::Index i = 0; i < 7; ++i) {
    const model::SinCos sc = model::sincos(q(i));
    ws.sin_q(i) = sc.s;
    ws.cos_q(i) = sc.c;
  }
}

// The generated parts alone, on the workspace through gen_state(). flatten, as in
// model/src/lwr4.cpp: inlined, gen_state()'s references are fixed offsets of ws.
[[gnu::flatten]] void run_mass_matrix(model::Workspace& ws) {
  model::GenState gs = model::gen_state(ws);
  model::gen::mass_matrix<double>(gs);
}
[[gnu::flatten]] void run_gravity_torque(model::Workspace& ws, const Vec3& gravity) {
  model::GenState gs = model::gen_state(ws);
  model::gen::gravity_torque<double>(gs, gravity);
}
[[gnu::flatten]] void run_coriolis_matrix(model::Workspace& ws) {
  model::GenState gs = model::gen_state(ws);
  model::gen::coriolis_matrix<double>(gs);
}

// ----------------------------------------------------------------- generated
void gen_fk_all_frames(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  std::size_t i = 0;
  for (auto _ : st) {
    model::update_kinematics(f.params, ws, f.states[i++ & (kNumStates - 1)].q);
    benchmark::DoNotOptimize(ws.frame[7].p.data());
  }
}
void gen_mass_matrix(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  std::size_t i = 0;
  for (auto _ : st) {
    sincos(ws, f.states[i++ & (kNumStates - 1)].q);
    run_mass_matrix(ws);
    benchmark::DoNotOptimize(ws.M.data());
  }
}
void gen_gravity(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  std::size_t i = 0;
  for (auto _ : st) {
    sincos(ws, f.states[i++ & (kNumStates - 1)].q);
    run_gravity_torque(ws, f.params.gravity);
    benchmark::DoNotOptimize(ws.g.data());
  }
}
void gen_coriolis_matrix(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  std::size_t i = 0;
  for (auto _ : st) {
    const test::State& s = f.states[i++ & (kNumStates - 1)];
    sincos(ws, s.q);
    ws.qd = s.qd;
    run_coriolis_matrix(ws);
    benchmark::DoNotOptimize(ws.C.data());
  }
}
void gen_coriolis_vector(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  Vec7 c;
  std::size_t i = 0;
  for (auto _ : st) {
    const test::State& s = f.states[i++ & (kNumStates - 1)];
    sincos(ws, s.q);
    ws.qd = s.qd;
    run_coriolis_matrix(ws);
    c.noalias() = ws.C * s.qd;
    benchmark::DoNotOptimize(c.data());
  }
}
void gen_jacobian_tool(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  Mat67 J;
  std::size_t i = 0;
  for (auto _ : st) {
    model::update_kinematics(f.params, ws, f.states[i++ & (kNumStates - 1)].q);
    model::point_jacobian(ws, Frame::kTool, Vec3::Zero(), J);
    benchmark::DoNotOptimize(J.data());
  }
}
void gen_jdot_qd_tool(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  Vec6 b;
  std::size_t i = 0;
  for (auto _ : st) {
    const test::State& s = f.states[i++ & (kNumStates - 1)];
    model::update_dynamics(f.params, ws, s.q, s.qd);
    model::point_jacobian_dot_qd(ws, Frame::kTool, Vec3::Zero(), b);
    benchmark::DoNotOptimize(b.data());
  }
}
void gen_rnea(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  Vec7 tau;
  std::size_t i = 0;
  for (auto _ : st) {
    const test::State& s = f.states[i++ & (kNumStates - 1)];
    model::inverse_dynamics(f.params, ws, s.q, s.qd, s.qdd, tau);
    benchmark::DoNotOptimize(tau.data());
  }
}
// update_dynamics alone: sincos, FK, velocity terms, M, C, g.
void gen_update_dynamics(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  std::size_t i = 0;
  for (auto _ : st) {
    const test::State& s = f.states[i++ & (kNumStates - 1)];
    model::update_dynamics(f.params, ws, s.q, s.qd);
    benchmark::DoNotOptimize(ws.M.data());
    benchmark::DoNotOptimize(ws.C.data());
  }
}
// The four point functions of the cycle on a workspace updated once (their own cost).
void gen_point_functions(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  model::update_dynamics(f.params, ws, f.states[0].q, f.states[0].qd);
  Mat67 Jt, Jw;
  Vec6 bt, bw;
  for (auto _ : st) {
    benchmark::DoNotOptimize(&ws);
    model::point_jacobian(ws, Frame::kTool, Vec3::Zero(), Jt);
    model::point_jacobian(ws, Frame::kWrist, Vec3::Zero(), Jw);
    model::point_jacobian_dot_qd(ws, Frame::kTool, Vec3::Zero(), bt);
    model::point_jacobian_dot_qd(ws, Frame::kWrist, Vec3::Zero(), bw);
    benchmark::DoNotOptimize(Jt.data());
    benchmark::DoNotOptimize(Jw.data());
    benchmark::DoNotOptimize(bt.data());
    benchmark::DoNotOptimize(bw.data());
  }
}
// One control cycle's set: M, the C matrix, g, J of tool tip and wrist, Jdot qd of both.
void gen_cycle_set(benchmark::State& st) {
  Fixture& f = fx();
  model::Workspace ws;
  Mat67 Jt, Jw;
  Vec6 bt, bw;
  std::size_t i = 0;
  for (auto _ : st) {
    const test::State& s = f.states[i++ & (kNumStates - 1)];
    model::update_dynamics(f.params, ws, s.q, s.qd);
    model::point_jacobian(ws, Frame::kTool, Vec3::Zero(), Jt);
    model::point_jacobian(ws, Frame::kWrist, Vec3::Zero(), Jw);
    model::point_jacobian_dot_qd(ws, Frame::kTool, Vec3::Zero(), bt);
    model::point_jacobian_dot_qd(ws, Frame::kWrist, Vec3::Zero(), bw);
    benchmark::DoNotOptimize(ws.M.data());
    benchmark::DoNotOptimize(ws.C.data());
    benchmark::DoNotOptimize(Jt.data());
    benchmark::DoNotOptimize(Jw.data());
    benchmark::DoNotOptimize(bt.data());
    benchmark::DoNotOptimize(bw.data());
  }
}

// ----------------------------------------------------------------- KDL
void kdl_fk_all_frames(benchmark::State& st) {
  Fixture& f = fx();
  std::vector<KDL::Frame> frames(7);
  std::size_t i = 0;
  for (auto _ : st) {
    f.fk.JntToCart(f.kdl_states[i++ & (kNumStates - 1)].q, frames);
    benchmark::DoNotOptimize(frames.data());
  }
}
void kdl_mass_matrix(benchmark::State& st) {
  Fixture& f = fx();
  KDL::JntSpaceInertiaMatrix H(7);
  std::size_t i = 0;
  for (auto _ : st) {
    f.dyn.JntToMass(f.kdl_states[i++ & (kNumStates - 1)].q, H);
    benchmark::DoNotOptimize(H.data.data());
  }
}
void kdl_gravity(benchmark::State& st) {
  Fixture& f = fx();
  KDL::JntArray g(7);
  std::size_t i = 0;
  for (auto _ : st) {
    f.dyn.JntToGravity(f.kdl_states[i++ & (kNumStates - 1)].q, g);
    benchmark::DoNotOptimize(g.data.data());
  }
}
// KDL has no C matrix; C_ij = sum_k Gamma_ijk qd_k with Gamma symmetric in (j, k), so the
// polarisation of the quadratic c(qd) = C(q, qd) qd gives column j:
// C e_j = (c(qd + e_j) - c(qd - e_j)) / 4 -- 14 Coriolis-vector calls.
void kdl_coriolis_matrix(benchmark::State& st) {
  Fixture& f = fx();
  KDL::JntArray cp(7), cm(7), v(7);
  Eigen::Matrix<double, 7, 7> C;
  std::size_t i = 0;
  for (auto _ : st) {
    const Fixture::KdlState& s = f.kdl_states[i++ & (kNumStates - 1)];
    for (unsigned j = 0; j < 7; ++j) {
      v = s.qd;
      v(j) += 1.0;
      f.dyn.JntToCoriolis(s.q, v, cp);
      v(j) -= 2.0;
      f.dyn.JntToCoriolis(s.q, v, cm);
      C.col(j) = 0.25 * (cp.data - cm.data);
    }
    benchmark::DoNotOptimize(C.data());
  }
}
void kdl_coriolis_vector(benchmark::State& st) {
  Fixture& f = fx();
  KDL::JntArray c(7);
  std::size_t i = 0;
  for (auto _ : st) {
    const Fixture::KdlState& s = f.kdl_states[i++ & (kNumStates - 1)];
    f.dyn.JntToCoriolis(s.q, s.qd, c);
    benchmark::DoNotOptimize(c.data.data());
  }
}
void kdl_jacobian_tool(benchmark::State& st) {
  Fixture& f = fx();
  KDL::Jacobian J(7);
  std::size_t i = 0;
  for (auto _ : st) {
    f.jac_tool.JntToJac(f.kdl_states[i++ & (kNumStates - 1)].q, J);
    benchmark::DoNotOptimize(J.data.data());
  }
}
void kdl_jdot_qd_tool(benchmark::State& st) {
  Fixture& f = fx();
  KDL::Twist t;
  std::size_t i = 0;
  for (auto _ : st) {
    const Fixture::KdlState& s = f.kdl_states[i++ & (kNumStates - 1)];
    f.jdot_tool.JntToJacDot(KDL::JntArrayVel(s.q, s.qd), t);
    benchmark::DoNotOptimize(&t);
  }
}
void kdl_rnea(benchmark::State& st) {
  Fixture& f = fx();
  KDL::JntArray tau(7);
  KDL::Wrenches fext(7, KDL::Wrench::Zero());
  std::size_t i = 0;
  for (auto _ : st) {
    const Fixture::KdlState& s = f.kdl_states[i++ & (kNumStates - 1)];
    f.id.CartToJnt(s.q, s.qd, s.qdd, fext, tau);
    benchmark::DoNotOptimize(tau.data.data());
  }
}
void kdl_cycle_set(benchmark::State& st) {
  Fixture& f = fx();
  KDL::JntSpaceInertiaMatrix H(7);
  KDL::JntArray g(7), cp(7), cm(7), v(7);
  Eigen::Matrix<double, 7, 7> C;
  KDL::Jacobian Jt(7), Jw(5);
  KDL::Twist bt, bw;
  std::size_t i = 0;
  for (auto _ : st) {
    const Fixture::KdlState& s = f.kdl_states[i++ & (kNumStates - 1)];
    f.dyn.JntToMass(s.q, H);
    for (unsigned j = 0; j < 7; ++j) {
      v = s.qd;
      v(j) += 1.0;
      f.dyn.JntToCoriolis(s.q, v, cp);
      v(j) -= 2.0;
      f.dyn.JntToCoriolis(s.q, v, cm);
      C.col(j) = 0.25 * (cp.data - cm.data);
    }
    f.dyn.JntToGravity(s.q, g);
    f.jac_tool.JntToJac(s.q, Jt);
    f.jac_wrist.JntToJac(s.q5, Jw);
    f.jdot_tool.JntToJacDot(KDL::JntArrayVel(s.q, s.qd), bt);
    f.jdot_wrist.JntToJacDot(KDL::JntArrayVel(s.q5, s.qd5), bw);
    benchmark::DoNotOptimize(H.data.data());
    benchmark::DoNotOptimize(C.data());
    benchmark::DoNotOptimize(Jt.data.data());
    benchmark::DoNotOptimize(&bw);
  }
}

// Pairs in print order: quantity, generated benchmark, KDL benchmark.
const char* const kPairs[][3] = {
    {"FK, 7 link frames (+ tool)", "gen/fk_all_frames", "kdl/fk_all_frames"},
    {"M(q)", "gen/mass_matrix", "kdl/mass_matrix"},
    {"C(q,qd) matrix", "gen/coriolis_matrix", "kdl/coriolis_matrix_14_calls"},
    {"C(q,qd) qd", "gen/coriolis_vector", "kdl/coriolis_vector"},
    {"g(q)", "gen/gravity", "kdl/gravity"},
    {"J tool tip (incl. FK)", "gen/jacobian_tool", "kdl/jacobian_tool"},
    {"Jdot qd tool tip", "gen/jdot_qd_tool", "kdl/jdot_qd_tool"},
    {"RNEA tau(q,qd,qdd)", "gen/rnea", "kdl/rnea"},
    {"cycle set", "gen/cycle_set", "kdl/cycle_set"},
};

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  RatioReporter() : ConsoleReporter(isatty(fileno(stdout)) ? OO_ColorTabular : OO_Tabular) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    // CPU time per iteration; with --benchmark_repetitions the median (it replaces the
    // individual repetitions, which come first).
    for (const Run& r : runs) {
      const std::string& name = r.run_name.function_name;
      if (r.run_type == Run::RT_Iteration && median_.count(name) == 0) ns_[name] = r.GetAdjustedCPUTime();
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median") {
        ns_[name] = r.GetAdjustedCPUTime();
        median_[name] = true;
      }
    }
  }
  void PrintRatios() const {
    std::printf("\n%-28s %14s %14s %10s\n", "quantity", "generated ns", "KDL ns", "KDL/gen");
    std::printf("(CPU time per call, median over repetitions when --benchmark_repetitions is given)\n");
    for (const auto& p : kPairs) {
      const auto g = ns_.find(p[1]);
      const auto k = ns_.find(p[2]);
      if (g == ns_.end() || k == ns_.end()) continue;
      std::printf("%-28s %14.1f %14.1f %9.1fx\n", p[0], g->second, k->second, k->second / g->second);
    }
    std::printf("(cycle set: M, C matrix, g, J of tool tip and wrist, Jdot qd of both)\n");
  }

 private:
  std::map<std::string, double> ns_;
  std::map<std::string, bool> median_;
};

}  // namespace

BENCHMARK(gen_fk_all_frames)->Name("gen/fk_all_frames");
BENCHMARK(kdl_fk_all_frames)->Name("kdl/fk_all_frames");
BENCHMARK(gen_mass_matrix)->Name("gen/mass_matrix");
BENCHMARK(kdl_mass_matrix)->Name("kdl/mass_matrix");
BENCHMARK(gen_coriolis_matrix)->Name("gen/coriolis_matrix");
BENCHMARK(kdl_coriolis_matrix)->Name("kdl/coriolis_matrix_14_calls");
BENCHMARK(gen_coriolis_vector)->Name("gen/coriolis_vector");
BENCHMARK(kdl_coriolis_vector)->Name("kdl/coriolis_vector");
BENCHMARK(gen_gravity)->Name("gen/gravity");
BENCHMARK(kdl_gravity)->Name("kdl/gravity");
BENCHMARK(gen_jacobian_tool)->Name("gen/jacobian_tool");
BENCHMARK(kdl_jacobian_tool)->Name("kdl/jacobian_tool");
BENCHMARK(gen_jdot_qd_tool)->Name("gen/jdot_qd_tool");
BENCHMARK(kdl_jdot_qd_tool)->Name("kdl/jdot_qd_tool");
BENCHMARK(gen_rnea)->Name("gen/rnea");
BENCHMARK(kdl_rnea)->Name("kdl/rnea");
BENCHMARK(gen_update_dynamics)->Name("gen/update_dynamics");
BENCHMARK(gen_point_functions)->Name("gen/point_functions");
BENCHMARK(gen_cycle_set)->Name("gen/cycle_set");
BENCHMARK(kdl_cycle_set)->Name("kdl/cycle_set");

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  reporter.PrintRatios();
  benchmark::Shutdown();
  return 0;
}
