// Loop timing on the host (issue 11): the real 1 kHz cycle of the firmware on an
// absolute-deadline loop, clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME), with
// mlockall(MCL_CURRENT | MCL_FUTURE) and SCHED_FIFO when permitted. Each cycle: wake at
// the deadline, read the "sensors" (the model plant of tests/support, an RK4 integration
// of eq. 1 over the previous period), run Controller<Case>::step(), apply the torque to
// the plant. Reports the distribution of step()'s execution time and of the wake-up
// lateness (now - deadline at wake-up): median, p99, p99.9, max; writes the samples
// (CSV) and a summary (JSON) for bench/timing/plot_loop_timing.py (histogram PNG).
//   lwrctl_loop_timing [--cycles N] [--case 1|2|3] [--out DIR] [--no-rt]
// The host is shared and noisy: these are wall-clock figures of this machine at this
// moment; the stable figures are the instruction counts (callgrind, target icount).
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "lwrctl/boards/replay.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "model_plant.hpp"

namespace {

namespace fw = lwrctl::firmware;
constexpr long kPeriodNs = 1000000;  // 1 kHz

long long ns(const timespec& t) { return static_cast<long long>(t.tv_sec) * 1000000000LL + t.tv_nsec; }
timespec now() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t;
}
void add_ns(timespec& t, long d) {
  t.tv_nsec += d;
  while (t.tv_nsec >= 1000000000L) { t.tv_nsec -= 1000000000L; ++t.tv_sec; }
}

struct Stats { double median, p99, p999, max, mean; };
Stats stats(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) {
    const std::size_t i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
    return v[std::min(i, v.size() - 1)];
  };
  double sum = 0.0;
  for (double x : v) sum += x;
  return {at(0.5), at(0.99), at(0.999), v.back(), sum / static_cast<double>(v.size())};
}

struct Options {
  int cycles = 10000;
  int case_no = 3;
  std::string out = ".";
  bool rt = true;
};

template <class Stack>
int run(const Options& o) {
  // Real-time set-up, each step reported (permitted or not).
  const bool locked = o.rt && mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  const int lock_errno = errno;
  sched_param sp{};
  sp.sched_priority = 80;
  const bool fifo = o.rt && sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
  const int fifo_errno = errno;

  lwrctl::test::Plant plant;
  fw::Controller<Stack> ctrl(plant.params);
  const fw::Config<Stack> cfg = lwrctl::boards::replay_config<Stack>();
  plant.q = cfg.null_space.q_d;
  if (Stack::kHasForceTask) plant.place_platform_at(cfg.null_space.q_d);
  // A 20 N push on link 3 for 0.4 s of every 2 s (the observer and the fallback work).
  plant.push = {lwrctl::model::Frame::kLink3, lwrctl::model::Vec3(0.0, 20.0, 0.0), 0.2, 0.6};
  if (ctrl.configure(cfg) != fw::Status::kOk ||
      ctrl.start(plant.q, plant.qd, plant.tip_force()) != fw::Status::kOk) {
    std::fprintf(stderr, "loop_timing: configure/start failed\n");
    return 1;
  }
  std::vector<double> exec_us(static_cast<std::size_t>(o.cycles)), late_us(exec_us.size());
  // Touch everything before the loop (mlockall(MCL_FUTURE) locks it as it is faulted in).
  std::fill(exec_us.begin(), exec_us.end(), 0.0);
  std::fill(late_us.begin(), late_us.end(), 0.0);

  timespec deadline = now();
  add_ns(deadline, kPeriodNs);
  int overruns = 0;
  for (int k = 0; k < o.cycles; ++k) {
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr) == EINTR) {}
    const timespec wake = now();
    fw::Input in;
    in.q = plant.q;
    in.qd = plant.qd;
    in.f_tip = plant.tip_force();
    in.dt = 1e-3;
    const timespec t0 = now();
    const fw::Output<Stack>& out = ctrl.step(in);
    const timespec t1 = now();
    plant.time = std::fmod(k * 1e-3, 2.0);
    plant.step(out.tau, 1e-3);
    const auto idx = static_cast<std::size_t>(k);
    late_us[idx] = static_cast<double>(ns(wake) - ns(deadline)) * 1e-3;
    exec_us[idx] = static_cast<double>(ns(t1) - ns(t0)) * 1e-3;
    add_ns(deadline, kPeriodNs);
    if (ns(now()) > ns(deadline)) ++overruns;  // the cycle's work ran past the next deadline
  }

  const Stats e = stats(exec_us), l = stats(late_us);
  std::printf("loop timing: case %d, %d cycles at 1 kHz (clock_nanosleep TIMER_ABSTIME, CLOCK_MONOTONIC)\n",
              o.case_no, o.cycles);
  std::printf("  mlockall: %s; SCHED_FIFO 80: %s\n", locked ? "yes" : (o.rt ? std::strerror(lock_errno) : "not asked"),
              fifo ? "yes" : (o.rt ? std::strerror(fifo_errno) : "not asked"));
  std::printf("  %-22s %9s %9s %9s %9s %9s\n", "[us]", "median", "p99", "p99.9", "max", "mean");
  std::printf("  %-22s %9.2f %9.2f %9.2f %9.2f %9.2f\n", "step() execution", e.median, e.p99, e.p999, e.max, e.mean);
  std::printf("  %-22s %9.2f %9.2f %9.2f %9.2f %9.2f\n", "wake-up lateness", l.median, l.p99, l.p999, l.max, l.mean);
  std::printf("  cycles whose work ran past the next deadline: %d\n", overruns);

  const std::string csv = o.out + "/loop_timing.csv", js = o.out + "/loop_timing.json";
  if (std::FILE* f = std::fopen(csv.c_str(), "w")) {
    std::fprintf(f, "cycle,lateness_us,step_us\n");
    for (std::size_t i = 0; i < exec_us.size(); ++i) std::fprintf(f, "%zu,%.3f,%.3f\n", i, late_us[i], exec_us[i]);
    std::fclose(f);
  }
  if (std::FILE* f = std::fopen(js.c_str(), "w")) {
    std::fprintf(f,
                 "{\"case\": %d, \"cycles\": %d, \"mlockall\": %s, \"sched_fifo\": %s, \"overruns\": %d,\n"
                 " \"step_us\": {\"median\": %.3f, \"p99\": %.3f, \"p99_9\": %.3f, \"max\": %.3f, \"mean\": %.3f},\n"
                 " \"lateness_us\": {\"median\": %.3f, \"p99\": %.3f, \"p99_9\": %.3f, \"max\": %.3f, \"mean\": %.3f}}\n",
                 o.case_no, o.cycles, locked ? "true" : "false", fifo ? "true" : "false", overruns, e.median,
                 e.p99, e.p999, e.max, e.mean, l.median, l.p99, l.p999, l.max, l.mean);
    std::fclose(f);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cycles" && i + 1 < argc) o.cycles = std::atoi(argv[++i]);
    else if (a == "--case" && i + 1 < argc) o.case_no = std::atoi(argv[++i]);
    else if (a == "--out" && i + 1 < argc) o.out = argv[++i];
    else if (a == "--no-rt") o.rt = false;
    else {
      std::fprintf(stderr, "usage: lwrctl_loop_timing [--cycles N] [--case 1|2|3] [--out DIR] [--no-rt]\n");
      return 2;
    }
  }
  if (o.cycles < 1) return 2;
  switch (o.case_no) {
    case 1: return run<fw::CaseI>(o);
    case 2: return run<fw::CaseII>(o);
    case 3: return run<fw::CaseIII>(o);
    default: return 2;
  }
}
