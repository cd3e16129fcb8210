#pragma once
// The studies' runs in parallel (robustness_study.cpp, collision_study.cpp): independent
// simulations, each writing only its own result slot.
#include <atomic>
#include <cstdio>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace lwrctl::sim {

// Calls run(i) for i in [0, n) on `jobs` threads (the calling one among them), in order of
// i as threads come free. With progress, "\r  <label>: k / n" on stderr, cleared at the
// end. The first exception a run throws is rethrown here once every thread has stopped
// (the other threads finish the run they are in and take no new one).
template <class Run>
void parallel_runs(int n, int jobs, Run&& run, const char* label, bool progress) {
  std::atomic<int> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::mutex mutex;
  std::exception_ptr error;
  auto worker = [&] {
    for (int i = next++; i < n && !failed; i = next++) {
      try {
        run(i);
      } catch (...) {
        const std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        failed = true;
        return;
      }
      const int k = ++done;
      if (progress) {
        const std::lock_guard<std::mutex> lock(mutex);
        std::fprintf(stderr, "\r  %s: %d / %d runs", label, k, n);
        std::fflush(stderr);
      }
    }
  };
  std::vector<std::thread> threads;
  for (int j = 1; j < jobs; ++j) threads.emplace_back(worker);
  worker();
  for (std::thread& t : threads) t.join();
  if (progress) std::fprintf(stderr, "\r%60s\r", "");
  if (error) std::rethrow_exception(error);
}

}  // namespace lwrctl::sim
