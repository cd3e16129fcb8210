// The board program's loop (firmware/boards/linux: board::run_loop) on the in-process bus
// with the emulated drives and a clock whose time is an input (issue 20 items 1, 4):
// the communication test's share of cycles in time, its verdict levels, lateness and
// feedback arrival; the end of every run on the bus; the kernel check; the firmware
// controller of the board program holding the arm.
#include <gtest/gtest.h>

#include <functional>

#include "emu_rig.hpp"
#include "firmware_controller.hpp"
#include "lwrctl/board/arm_bus.hpp"
#include "lwrctl/board/loop.hpp"
#include "lwrctl/firmware/paper_cases.hpp"

using namespace emu_test;
namespace board = lwrctl::board;

namespace {

// Time as an input: sleep_until lets the master's frames reach the nodes a quarter
// period later (the nodes answer the SYNC there), then wakes `lateness(k)` ns after the
// deadline and delivers what the nodes sent. wait_frames advances 50 us and delivers.
struct RigClock final : board::LoopClock {
  TwoBusRig& r;
  std::function<std::uint64_t(long)> lateness = [](long) { return std::uint64_t{0}; };
  std::function<bool(long)> stop_at = [](long) { return false; };
  long wakes = 0;
  explicit RigClock(TwoBusRig& rig) : r(rig) {}
  std::uint64_t now_ns() override { return r.now; }
  void sleep_until(std::uint64_t t) override {
    if (t < r.now) t = r.now;
    const std::uint64_t mid = r.now + (t - r.now) / 4;
    r.deliver(mid);
    for (auto& b : r.buses) b.rack.step(mid);
    r.now = t + lateness(wakes++);
    r.deliver(r.now);
  }
  bool wait_frames(std::uint64_t until) override {
    r.now = std::min(until, r.now + 50'000);
    r.deliver(r.now);
    return true;
  }
  bool stop_requested() override { return stop_at(wakes); }
};

// Zero torque; at the start (bring-up done) installs the test's bus faults, so their
// frame counts start with the run's first cycle.
struct FaultsAtStart final : board::CycleController {
  std::function<void()> install;
  board::ZeroTorque zero;
  bool start(const hal::JointFeedback& fb, double dt, std::string& why) override {
    if (install) install();
    return zero.start(fb, dt, why);
  }
  const board::CycleReply& cycle(const hal::JointFeedback& fb, double dt) override {
    return zero.cycle(fb, dt);
  }
};

struct LoopRun {
  TwoBusRig rig;
  RigClock clock{rig};
  std::vector<long> running;                  // on_running's calls
  std::vector<board::NodeIdentity> identity;  // LoopOptions::identity
  board::LoopResult go(board::CycleController& ctl, long steps, std::uint64_t window_ns = 0) {
    can::Port* const ports[] = {rig.buses[0].master, rig.buses[1].master};
    EXPECT_EQ(rig.jd.init(std::span<can::Port* const>(ports), rig.config()), hal::Status::kOk);
    board::LoopOptions o;
    o.steps = steps;
    o.period_ns = kMs;
    o.feedback_window_ns = window_ns;
    o.startup_timeout_s = 2.0;
    o.on_running = [this](long cycles) { running.push_back(cycles); };
    o.identity = identity;
    return board::run_loop(rig.jd, std::span<can::Port* const>(ports), clock, ctl, o);
  }
  void drop_tpdo1(std::size_t bus, std::uint8_t node, std::uint32_t nth) {
    can::FaultRule f{};
    f.kind = can::FaultKind::kDrop;
    f.id = 0x180u + node;
    f.nth = nth;
    ASSERT_EQ(rig.buses[bus].bus.add_fault(f), hal::Status::kOk);
  }
  // Every drive ends switch on disabled, every node NMT stopped.
  void expect_ended() {
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      EXPECT_EQ(rig.drives[j]->state(), c402::DriveState::kSwitchOnDisabled) << "joint " << j + 1;
      EXPECT_EQ(rig.drives[j]->nmt(), c301::NmtState::kStopped) << "joint " << j + 1;
    }
    EXPECT_EQ(rig.sensor->nmt(), c301::NmtState::kStopped);
  }
};

}  // namespace

TEST(BoardLoop, CleanBusEveryCycleInTimeAndTheDrivesEndDisabled) {
  LoopRun t;
  board::ZeroTorque zero;
  const board::LoopResult r = t.go(zero, 200);
  ASSERT_EQ(r.rc, board::kExitOk) << r.why;
  EXPECT_EQ(r.cycles, 200);
  EXPECT_GT(r.startup_cycles, 0);
  EXPECT_EQ(t.running, std::vector<long>{r.startup_cycles});  // "running", once
  EXPECT_EQ(r.rows.size(), 200u);
  EXPECT_TRUE(r.drives_disabled);
  (void)t.clock.sleep_until(t.rig.now + kMs);  // the NMT stop reaches the nodes
  t.expect_ended();
  const board::CommReport c = board::communication_report(r);
  EXPECT_EQ(c.cycles, 199);  // the first cycle runs on the bring-up's feedback
  EXPECT_EQ(c.in_time, 199);
  EXPECT_EQ(c.lost_feedback, 0);
  EXPECT_EQ(c.verdict, board::CommVerdict::kOk);
  EXPECT_EQ(c.late_max_us, 0.0);
}

// 8 lost TPDOs of joint 2 in 99 counted cycles: 91/99 = 91.9 % in time, a warning.
TEST(BoardLoop, LostFeedbackBelow95PercentIsAWarning) {
  LoopRun t;
  FaultsAtStart ctl;
  ctl.install = [&] {
    for (std::uint32_t k = 1; k <= 8; ++k) t.drop_tpdo1(0, 2, 10 * k);
  };
  const board::LoopResult r = t.go(ctl, 100);
  ASSERT_EQ(r.rc, board::kExitOk) << r.why;
  const board::CommReport c = board::communication_report(r);
  EXPECT_EQ(c.cycles, 99);
  EXPECT_EQ(c.lost_feedback, 8);
  EXPECT_EQ(c.in_time, 91);
  EXPECT_NEAR(c.share, 91.0 / 99.0, 1e-12);
  EXPECT_EQ(c.verdict, board::CommVerdict::kWarning);
  EXPECT_EQ(r.late_frames, 8);
  EXPECT_TRUE(r.drives_disabled);
}

// 16 lost TPDOs on both buses, in different cycles: 83/99 in time, insufficient.
TEST(BoardLoop, LostFeedbackBelow90PercentIsInsufficient) {
  LoopRun t;
  FaultsAtStart ctl;
  ctl.install = [&] {
    for (std::uint32_t k = 1; k <= 8; ++k) {
      t.drop_tpdo1(0, 2, 10 * k);
      t.drop_tpdo1(1, 6, 10 * k + 5);
    }
  };
  const board::LoopResult r = t.go(ctl, 100);
  ASSERT_EQ(r.rc, board::kExitOk) << r.why;
  const board::CommReport c = board::communication_report(r);
  EXPECT_EQ(c.lost_feedback, 16);
  EXPECT_EQ(c.in_time, 83);
  EXPECT_EQ(c.verdict, board::CommVerdict::kInsufficient);
}

// The verdict levels at their boundaries (libfranka's: 95 % and 90 %).
TEST(BoardLoop, VerdictLevels) {
  struct Case {
    long in_time;
    board::CommVerdict v;
  };
  for (const Case& k :
       {Case{1000, board::CommVerdict::kOk}, Case{950, board::CommVerdict::kOk},
        Case{949, board::CommVerdict::kWarning}, Case{900, board::CommVerdict::kWarning},
        Case{899, board::CommVerdict::kInsufficient}, Case{0, board::CommVerdict::kInsufficient}}) {
    board::LoopResult r;
    r.late_us.assign(1001, 0.0);
    r.feedback_us.assign(1001, 0.0);
    for (long i = 1 + k.in_time; i <= 1000; ++i) r.feedback_us[static_cast<std::size_t>(i)] = -1.0;
    const board::CommReport c = board::communication_report(r);
    EXPECT_EQ(c.cycles, 1000);
    EXPECT_EQ(c.in_time, k.in_time);
    EXPECT_EQ(c.verdict, k.v) << k.in_time;
  }
}

// Wake-up lateness: every 10th wake 300 us late, one 700 us (more than half a period: a
// late cycle); the percentiles report it.
TEST(BoardLoop, WakeUpLatenessPercentiles) {
  LoopRun t;
  long run_start = -1;
  FaultsAtStart ctl;
  ctl.install = [&] { run_start = t.clock.wakes; };
  t.clock.lateness = [&](long w) -> std::uint64_t {
    if (run_start < 0) return 0;
    const long k = w - run_start + 1;  // the k-th cycle of the run
    if (k == 55) return 700'000;
    return k % 10 == 0 ? 300'000 : 0;
  };
  const board::LoopResult r = t.go(ctl, 201);
  ASSERT_EQ(r.rc, board::kExitOk) << r.why;
  const board::CommReport c = board::communication_report(r);
  EXPECT_EQ(c.cycles, 200);
  EXPECT_EQ(c.late_p50_us, 0.0);
  EXPECT_EQ(c.late_p99_us, 300.0);
  EXPECT_EQ(c.late_max_us, 700.0);
  EXPECT_EQ(r.late_cycles, 1);
  EXPECT_EQ(c.in_time, 200);
}

// TPDO1 of joint 3 held back for one delivery arrives with the first poll after the
// wake-up (50 us later on this clock): within a 500 us feedback window every cycle is in
// time, and the arrival is measured.
TEST(BoardLoop, FeedbackWindowWaitsForLateTpdos) {
  LoopRun t;
  FaultsAtStart ctl;
  ctl.install = [&] {
    can::FaultRule f{};
    f.kind = can::FaultKind::kDelayDeliveries;
    f.id = 0x183;
    f.deliveries = 1;
    ASSERT_EQ(t.rig.buses[0].bus.add_fault(f), hal::Status::kOk);
  };
  const board::LoopResult r = t.go(ctl, 100, 500'000);
  ASSERT_EQ(r.rc, board::kExitOk) << r.why;
  const board::CommReport c = board::communication_report(r);
  EXPECT_EQ(c.in_time, c.cycles);
  EXPECT_EQ(c.feedback_p50_us, 50.0);
  EXPECT_EQ(c.feedback_max_us, 50.0);
}

// A stop request (SIGINT) ends the run with exit 9, the drives disabled.
TEST(BoardLoop, StopRequestEndsTheRunOnTheBus) {
  LoopRun t;
  long run_start = -1;
  FaultsAtStart ctl;
  ctl.install = [&] { run_start = t.clock.wakes; };
  t.clock.stop_at = [&](long w) { return run_start >= 0 && w - run_start >= 20; };
  const board::LoopResult r = t.go(ctl, 1000);
  EXPECT_EQ(r.rc, board::kExitInterrupted);
  EXPECT_EQ(r.cycles, 20);
  EXPECT_TRUE(r.drives_disabled);
}

// The board program's controller (Case I, the firmware's default gains) starts at the
// measured q and holds the arm at the ready pose: no fault, finite torque.
TEST(BoardLoop, FirmwareControllerHoldsWhereTheArmIs) {
  LoopRun t;
  const lwrctl::model::Vec7 q = lwrctl::firmware::ready_pose();
  for (std::size_t j = 0; j < 7; ++j) t.rig.plant.q[j] = q[static_cast<Eigen::Index>(j)];
  board::FirmwareController<lwrctl::firmware::CaseI> ctl(
      lwrctl::model::nominal_params(), lwrctl::firmware::default_config<lwrctl::firmware::CaseI>());
  const board::LoopResult r = t.go(ctl, 100);
  ASSERT_EQ(r.rc, board::kExitOk) << r.why;
  ASSERT_EQ(r.rows.size(), 100u);
  for (const auto& row : r.rows) {
    EXPECT_EQ(row.mode, static_cast<int>(lwrctl::firmware::Mode::kTasks));
    for (std::size_t j = 0; j < 7; ++j)
      EXPECT_NEAR(row.q[j], q[static_cast<Eigen::Index>(j)], 1e-3);
  }
  // Holding still: the torque is the gravity torque the drives received (not zero).
  double norm = 0;
  for (double v : r.rows.back().tau) norm += v * v;
  EXPECT_GT(norm, 1.0);
}

// The controller refusing its start (a singular q: the arm stretched out) ends the run
// with exit 3, nothing but zero torque sent, the drives disabled.
TEST(BoardLoop, RefusedStartEndsTheRunOnTheBus) {
  LoopRun t;  // HoldPlant q = 0: the arm upright, singular
  board::FirmwareController<lwrctl::firmware::CaseI> ctl(
      lwrctl::model::nominal_params(), lwrctl::firmware::default_config<lwrctl::firmware::CaseI>());
  const board::LoopResult r = t.go(ctl, 100);
  EXPECT_EQ(r.rc, board::kExitConfig);
  EXPECT_NE(r.why.find("refuses"), std::string::npos) << r.why;
  EXPECT_EQ(r.cycles, 0);
  EXPECT_TRUE(r.drives_disabled);
}

namespace {
// The emulated nodes' identities as the example EDS files give them
// (firmware/boards/linux/config/lwrctl_drive.eds, lwrctl_ft_sensor.eds).
std::vector<board::NodeIdentity> arm_identities(const hal::JointDrivesConfig& layout) {
  std::vector<board::NodeIdentity> ids;
  for (std::size_t j = 0; j < hal::kJointCount; ++j)
    ids.push_back({layout.node[j], layout.bus[j], "joint " + std::to_string(j + 1), "drive.eds",
                   0x00020192, 0x4C575243, 0x0192, 0x00010000});
  ids.push_back({layout.sensor.node, layout.sensor.bus, "force sensor", "sensor.eds", 0x00000194,
                 0x4C575243, 0x0194, 0x00010000});
  return ids;
}
// SDO requests (0x600 + node) the master sent on each bus: the command specifiers.
std::vector<std::uint8_t> sdo_commands(const TwoBusRig& rig, std::size_t bus) {
  std::vector<std::uint8_t> cs;
  for (const can::Frame& f : rig.buses[bus].log.frames)
    if ((f.id & 0x780u) == 0x600u) cs.push_back(f.data[0]);
  return cs;
}
std::vector<std::uint8_t> sdo_commands(const TwoBusRig& rig) {
  std::vector<std::uint8_t> cs = sdo_commands(rig, 0), c1 = sdo_commands(rig, 1);
  cs.insert(cs.end(), c1.begin(), c1.end());
  return cs;
}
}  // namespace

// 0x1000 and 0x1018:01-03 of every node against its EDS identity, before the facade
// configures: all match, the run goes on.
TEST(BoardIdentity, MatchingNodesRunOn) {
  LoopRun t;
  board::ZeroTorque zero;
  t.identity = arm_identities(t.rig.layout);
  const board::LoopResult r = t.go(zero, 20);
  EXPECT_EQ(r.rc, board::kExitOk) << r.why;
  EXPECT_EQ(r.cycles, 20);
  // On each bus the first 16 SDO requests are the 4 uploads of each of its 4 nodes; the
  // facade's configuration (downloads among them) follows.
  for (std::size_t b = 0; b < 2; ++b) {
    const std::vector<std::uint8_t> cs = sdo_commands(t.rig, b);
    ASSERT_GT(cs.size(), 16u);
    for (std::size_t i = 0; i < 16; ++i) EXPECT_EQ(cs[i], 0x40) << "bus " << b << " request " << i;
    EXPECT_NE(std::find(cs.begin() + 16, cs.end(), 0x23), cs.end());  // 4-byte downloads
  }
}

// A revision the EDS does not name: the run ends before the facade writes anything, and
// the message names the node, the object, both values and the EDS file.
TEST(BoardIdentity, WrongRevisionEndsTheRunBeforeAnyWrite) {
  LoopRun t;
  board::ZeroTorque zero;
  std::vector<board::NodeIdentity> ids = arm_identities(t.rig.layout);
  ids[2].revision = 0x00020000;
  t.identity = ids;
  const board::LoopResult r = t.go(zero, 20);
  EXPECT_EQ(r.rc, board::kExitBus);
  EXPECT_EQ(
      r.why,
      "wrong device: joint 3 (node 3): 0x1018:03 (revision number) read 0x00010000, drive.eds "
      "says 0x00020000");
  EXPECT_EQ(r.cycles, 0);
  EXPECT_EQ(r.startup_cycles, 0);
  for (const std::uint8_t c : sdo_commands(t.rig)) EXPECT_EQ(c, 0x40) << "an SDO download was sent";
  // Joints 1 and 2 checked in full, joint 3 up to its revision: 4 + 4 + 4 uploads.
  EXPECT_EQ(sdo_commands(t.rig).size(), 12u);
}

TEST(BoardKernel, RealTimeCheck) {
  struct Case {
    const char* sys;
    const char* uname_v;
    board::KernelRt want;
  };
  for (const Case& c : {
           Case{"1", "#1 SMP PREEMPT_RT Debian 6.1.0-rt", board::KernelRt::kPreemptRt},
           Case{"", "#1 SMP PREEMPT_RT Tue Jan 1", board::KernelRt::kPreemptRt},
           Case{"1", "#1 SMP", board::KernelRt::kPreemptRt},
           Case{"0", "#1 SMP PREEMPT_DYNAMIC Debian 6.1.0", board::KernelRt::kPreempt},
           Case{"", "#1 SMP PREEMPT Tue", board::KernelRt::kPreempt},
           Case{"", "#1 SMP Debian 6.1.0", board::KernelRt::kNone},
       }) {
    EXPECT_EQ(board::classify_kernel(c.sys, c.uname_v), c.want) << c.sys << " / " << c.uname_v;
  }
}
