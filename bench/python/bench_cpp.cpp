// The C++ side of bench/python/bench.py: the same calls the Python benchmark makes,
// timed by Google Benchmark. Case II step() on a fixed input (default configuration,
// started at q_d + 0.02 rad), and update_dynamics (M, C, g) of one state.
#include <benchmark/benchmark.h>

#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/firmware/paper_cases.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace {

using namespace lwrctl::firmware;
using lwrctl::model::Vec3;
using lwrctl::model::Vec7;

void BM_CaseII_step(benchmark::State& state) {
  Controller<CaseII> ctrl(lwrctl::model::nominal_params());
  const Config<CaseII> cfg = default_config<CaseII>();
  if (ctrl.configure(cfg) != Status::kOk) state.SkipWithError("configure");
  Input in;
  in.q = cfg.null_space.q_d + Vec7::Constant(0.02);
  in.qd = Vec7::Zero();
  if (ctrl.start(in.q, in.qd, Vec3::Zero()) != Status::kOk) state.SkipWithError("start");
  for (auto _ : state) {
    const Output<CaseII>& out = ctrl.step(in);
    benchmark::DoNotOptimize(out.tau.data());
  }
}
BENCHMARK(BM_CaseII_step);

void BM_update_dynamics(benchmark::State& state) {
  const auto params = lwrctl::model::nominal_params();
  lwrctl::model::Workspace ws{};
  const Vec7 q = (Vec7() << 0.1, 0.5, -0.2, -1.2, 0.3, 0.8, -0.1).finished();
  const Vec7 qd = Vec7::Constant(0.1);
  for (auto _ : state) {
    lwrctl::model::update_dynamics(params, ws, q, qd);
    benchmark::DoNotOptimize(ws.M.data());
  }
}
BENCHMARK(BM_update_dynamics);

}  // namespace

BENCHMARK_MAIN();
