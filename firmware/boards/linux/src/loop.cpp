#include "lwrctl/board/loop.hpp"

#include <algorithm>
#include <bit>
#include <cstdio>

#include "lwrctl/board/arm_bus.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"

namespace lwrctl::board {

namespace {
constexpr std::uint8_t kAllJoints = 0x7F;

int missing(const hal::JointFeedback& fb) {
  return std::popcount(static_cast<unsigned>(static_cast<std::uint8_t>(~fb.fresh) & kAllJoints)) +
         (fb.force_fresh ? 0 : 1);
}
}  // namespace

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

bool check_identity(std::span<hal::can::Port* const> ports, LoopClock& clock,
                    const NodeIdentity& id, std::uint64_t timeout_ns, std::string& why) {
  namespace c301 = hal::cia301;
  struct Object {
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t expected;
    const char* name;
  };
  const Object objects[] = {{0x1000, 0, id.device_type, "device type"},
                            {0x1018, 1, id.vendor, "vendor-ID"},
                            {0x1018, 2, id.product, "product code"},
                            {0x1018, 3, id.revision, "revision number"}};
  if (id.bus >= ports.size()) {
    why = id.who + ": no bus " + std::to_string(id.bus);
    return false;
  }
  hal::can::Port& port = *ports[id.bus];
  char b[320];
  for (const Object& o : objects) {
    c301::SdoClient sdo;
    hal::can::Frame req{}, abort{};
    const std::uint64_t t0 = clock.now_ns();
    if (sdo.start_upload(id.node, o.index, o.sub, t0, timeout_ns, req) != hal::Status::kOk ||
        port.send(req) != hal::Status::kOk) {
      why = id.who + ": cannot send the SDO request";
      return false;
    }
    std::uint64_t t = t0;
    for (;;) {
      std::array<hal::can::Frame, 16> rx{};
      const std::size_t n = port.poll(rx);
      bool done = false;
      for (std::size_t i = 0; i < n && !done; ++i) {
        switch (sdo.on_frame(rx[i], abort)) {
          case c301::SdoRx::kIgnored:
            break;
          case c301::SdoRx::kCompleted:
            done = true;
            break;
          case c301::SdoRx::kServerAborted:
            std::snprintf(
                b, sizeof b, "%s (node %u): read of 0x%04X:%02X (%s) refused with 0x%08X (%s)",
                id.who.c_str(), static_cast<unsigned>(id.node), static_cast<unsigned>(o.index),
                static_cast<unsigned>(o.sub), o.name, static_cast<unsigned>(sdo.abort_code()),
                c301::sdo_abort_name(sdo.abort_code()));
            why = b;
            return false;
          case c301::SdoRx::kProtocolError:
            (void)port.send(abort);
            why = id.who + ": SDO protocol error reading " + o.name;
            return false;
        }
      }
      if (done) break;
      if (sdo.check_timeout(clock.now_ns(), abort)) {
        (void)port.send(abort);
        std::snprintf(b, sizeof b, "%s (node %u): read of 0x%04X:%02X (%s) not answered in time",
                      id.who.c_str(), static_cast<unsigned>(id.node),
                      static_cast<unsigned>(o.index), static_cast<unsigned>(o.sub), o.name);
        why = b;
        return false;
      }
      t += 1'000'000;
      clock.sleep_until(t);
    }
    if (sdo.value() != o.expected) {
      std::snprintf(b, sizeof b, "%s (node %u): 0x%04X:%02X (%s) read 0x%08X, %s says 0x%08X",
                    id.who.c_str(), static_cast<unsigned>(id.node), static_cast<unsigned>(o.index),
                    static_cast<unsigned>(o.sub), o.name, static_cast<unsigned>(sdo.value()),
                    id.source.c_str(), static_cast<unsigned>(o.expected));
      why = b;
      return false;
    }
  }
  return true;
}

LoopResult run_loop(hal::JointDrives& jd, std::span<hal::can::Port* const> ports, LoopClock& clock,
                    CycleController& ctl, const LoopOptions& o) {
  LoopResult res;
  const std::uint64_t period = o.period_ns;
  std::uint64_t deadline = clock.now_ns();
  hal::JointFeedback fb{};
  const std::array<double, hal::kJointCount> zero{};
  auto end_run = [&] {
    res.drives_disabled = end_run_on_bus(jd, ports, clock.now_ns(), [&] {
      deadline += period;
      clock.sleep_until(deadline);
      return clock.now_ns();
    });
    res.counters = jd.counters();
    for (std::uint8_t node = 1; node < res.emcy_count.size(); ++node) {
      res.emcy_count[node] = jd.emcy().count(node);
      res.emcy_last[node] = jd.emcy().last(node).code;
    }
  };

  // The nodes' identities against their EDS files first: a node that is not the device
  // the bus file names gets no writes (the facade then checks 0x1000's profile again).
  for (const NodeIdentity& id : o.identity) {
    // The node's own SDO timeout when the facade has one for it (a bus file's per-node
    // sdo_timeout_ms), else the loop's.
    const hal::JointDrivesConfig& c = jd.config();
    const std::uint64_t own = id.slot < c.per_node.size() ? c.per_node[id.slot].sdo_timeout_ns : 0;
    const std::uint64_t timeout = own != 0 ? own : o.sdo_timeout_ns;
    if (std::string why; !check_identity(ports, clock, id, timeout, why)) {
      res.rc = kExitBus;
      res.why = "wrong device: " + why;
      deadline = clock.now_ns();
      end_run();
      return res;
    }
  }
  deadline = clock.now_ns();
  // Bring-up: configure, activate; zero torque until every drive is enabled.
  if (jd.configure(clock.now_ns()) != hal::Status::kOk) {
    res.rc = kExitBus;
    res.why = "the facade refused to start the configuration";
    return res;
  }
  bool activating = false;
  const double period_s = static_cast<double>(period) * 1e-9;
  for (;;) {
    deadline += period;
    clock.sleep_until(deadline);
    if (clock.stop_requested()) {
      res.rc = kExitInterrupted;
      res.why = "interrupted during bring-up";
      end_run();
      return res;
    }
    (void)jd.read(clock.now_ns(), fb);
    if (jd.state() == hal::DrivesState::kInactive && !activating) {
      (void)jd.activate(clock.now_ns());
      activating = true;
    }
    if (jd.state() == hal::DrivesState::kError) {
      res.rc = kExitBus;
      res.why = "bring-up failed: " + describe_facade_error(jd);
      end_run();
      return res;
    }
    if (jd.state() == hal::DrivesState::kActive) break;
    (void)jd.write(clock.now_ns(), zero);
    if (++res.startup_cycles > static_cast<long>(o.startup_timeout_s / period_s)) {
      res.rc = kExitStartTimeout;
      res.why = "start-up timeout: the drives did not come up within " +
                std::to_string(o.startup_timeout_s) + " s (state " +
                std::to_string(static_cast<int>(jd.state())) + ", " +
                std::to_string(jd.config_steps_done()) + "/" +
                std::to_string(jd.config_steps_total()) + " SDO steps)";
      end_run();
      return res;
    }
  }
  if (o.on_running) o.on_running(res.startup_cycles);
  // The controller starts on the feedback of the first SYNC with every drive enabled.
  if (std::string why; !ctl.start(fb, o.dt, why)) {
    res.rc = kExitConfig;
    res.why = why;
    end_run();
    return res;
  }

  const auto n = static_cast<std::size_t>(std::max(o.steps, 0L));
  if (o.record) res.rows.reserve(n);
  res.late_us.reserve(n);
  res.step_us.reserve(n);
  res.feedback_us.reserve(n);
  for (; res.cycles < o.steps; ++res.cycles) {
    double feedback_us = 0.0;
    if (res.cycles > 0) {
      deadline += period;
      clock.sleep_until(deadline);
      const std::uint64_t woke = clock.now_ns();
      res.late_us.push_back(woke > deadline ? static_cast<double>(woke - deadline) * 1e-3 : 0.0);
      if (woke > deadline + period / 2) ++res.late_cycles;
      // Overrun by whole periods (the process was not scheduled): the missed periods are
      // dropped, not run back to back; the plant is paced by SYNC, so simulated time
      // stays the cycle count times dt.
      if (woke > deadline + period) {
        res.skipped_periods += static_cast<long>((woke - deadline) / period);
        deadline += (woke - deadline) / period * period;
      }
      (void)jd.read(woke, fb);
      // Feedback window: read again as TPDOs arrive (the facade accumulates the fresh
      // bits of the reads since its last SYNC).
      const std::uint64_t window_end = woke + o.feedback_window_ns;
      std::uint64_t last = woke;
      while (missing(fb) > 0 && clock.now_ns() < window_end) {
        if (!clock.wait_frames(window_end)) break;
        last = clock.now_ns();
        (void)jd.read(last, fb);
      }
      const int miss = missing(fb);
      if (miss > 0) ++res.late_frames;
      res.lost_feedback += miss;
      feedback_us = miss > 0 ? -1.0 : static_cast<double>(last - woke) * 1e-3;
    } else {
      res.late_us.push_back(0.0);
    }
    res.feedback_us.push_back(feedback_us);
    if (clock.stop_requested()) {
      res.rc = kExitInterrupted;
      res.why = "interrupted";
      break;
    }
    if (jd.state() == hal::DrivesState::kError) {
      res.rc = kExitBus;
      res.why = describe_facade_error(jd);
      break;
    }
    const std::uint64_t s0 = clock.now_ns();
    const CycleReply& r = ctl.cycle(fb, o.dt);
    (void)jd.write(clock.now_ns(), r.tau);
    res.step_us.push_back(static_cast<double>(clock.now_ns() - s0) * 1e-3);
    if (o.record)
      res.rows.push_back(CycleRecord{static_cast<double>(res.cycles) * o.dt, fb.q, r.tau, r.mode,
                                     fb.fresh, fb.force_fresh, res.late_us.back(),
                                     res.step_us.back(), feedback_us});
    if (r.fault) {
      ++res.cycles;
      res.rc = kExitFault;
      res.why = "the controller latched a fault (stale data)";
      break;
    }
  }
  // Disable (the facade's deactivate: controlwords 0x0007, 0x0006, 0x0000), then NMT
  // stop of every node.
  end_run();
  return res;
}

CommReport communication_report(const LoopResult& r) {
  CommReport c;
  // The first cycle runs on the bring-up's feedback: it has no lateness of its own.
  std::vector<double> late, fb;
  for (std::size_t i = 1; i < r.feedback_us.size(); ++i) {
    ++c.cycles;
    late.push_back(r.late_us[i]);
    if (r.feedback_us[i] >= 0) {
      ++c.in_time;
      fb.push_back(r.feedback_us[i]);
    }
  }
  c.lost_feedback = r.lost_feedback;
  c.share = c.cycles > 0 ? static_cast<double>(c.in_time) / static_cast<double>(c.cycles) : 0.0;
  c.late_p50_us = quantile(late, 0.5);
  c.late_p99_us = quantile(late, 0.99);
  c.late_max_us = late.empty() ? 0.0 : *std::max_element(late.begin(), late.end());
  c.feedback_p50_us = quantile(fb, 0.5);
  c.feedback_p99_us = quantile(fb, 0.99);
  c.feedback_max_us = fb.empty() ? 0.0 : *std::max_element(fb.begin(), fb.end());
  c.verdict = c.share < kCommInsufficientShare ? CommVerdict::kInsufficient
              : c.share < kCommWarningShare    ? CommVerdict::kWarning
                                               : CommVerdict::kOk;
  return c;
}

const char* verdict_name(CommVerdict v) {
  switch (v) {
    case CommVerdict::kOk:
      return "ok";
    case CommVerdict::kWarning:
      return "warning";
    case CommVerdict::kInsufficient:
      return "insufficient";
  }
  return "?";
}

KernelRt classify_kernel(const std::string& sys_kernel_realtime, const std::string& uname_version) {
  if (!sys_kernel_realtime.empty() && sys_kernel_realtime[0] == '1') return KernelRt::kPreemptRt;
  if (uname_version.find("PREEMPT_RT") != std::string::npos) return KernelRt::kPreemptRt;
  if (uname_version.find("PREEMPT") != std::string::npos) return KernelRt::kPreempt;
  return KernelRt::kNone;
}

const char* kernel_rt_name(KernelRt k) {
  switch (k) {
    case KernelRt::kPreemptRt:
      return "PREEMPT_RT";
    case KernelRt::kPreempt:
      return "preemptible, not PREEMPT_RT";
    case KernelRt::kNone:
      return "not preemptible (no PREEMPT_RT)";
  }
  return "?";
}

}  // namespace lwrctl::board
