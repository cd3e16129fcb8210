// SocketCanPort on real SocketCAN (issue 10): vcan0 (CAN FD) and vcan1 (slow bus with a
// short queue) of the VM that tests/vcan/run-in-vm.sh boots; can-utils (cansend, candump)
// as the independent peer. Outside such a VM (no AF_CAN, no vcan0) every test is
// SKIPPED with the reason; inside it (LWRCTL_VCAN_REQUIRED=1) a missing interface or tool
// is a failure, so that a broken VM set-up cannot pass as skips.
// Timing inside the VM (software emulation) is noisy: the tests assert order, content,
// counts and bounds that hold however slow the guest is, no latencies.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/hal/can/frame.hpp"
#include "lwrctl/hal/can/socketcan_port.hpp"

extern char** environ;

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;
using namespace std::chrono_literals;

namespace {

constexpr const char* kBus = "vcan0";
constexpr const char* kSlowBus = "vcan1";

bool required() { return std::getenv("LWRCTL_VCAN_REQUIRED") != nullptr; }

// Skips (or, in the VM, fails) the current test when `what` is missing.
#define LWRCTL_REQUIRE(cond, what)                                                        \
  do {                                                                                    \
    if (!(cond)) {                                                                        \
      if (required()) FAIL() << "inside the vcan VM, but " << what;                       \
      GTEST_SKIP() << what << " (tests/vcan/run-in-vm.sh runs this in a VM that has it)"; \
    }                                                                                     \
  } while (0)

std::uint64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000u +
         static_cast<std::uint64_t>(ts.tv_nsec);
}

Frame classic(std::uint32_t id, std::vector<std::uint8_t> bytes, bool extended = false) {
  Frame f{};
  EXPECT_EQ(make_classic(id, bytes, f, extended), Status::kOk);
  return f;
}

Frame fd(std::uint32_t id, std::size_t len, bool brs, bool extended = false,
         std::uint8_t seed = 0) {
  std::vector<std::uint8_t> bytes(len);
  for (std::size_t i = 0; i < len; ++i) bytes[i] = static_cast<std::uint8_t>(seed + 7 * i + 1);
  Frame f{};
  EXPECT_EQ(make_fd(id, bytes, f, brs, extended), Status::kOk);
  return f;
}

// Everything `port` receives within `timeout` after the first frame, up to `max` frames.
std::vector<Frame> receive(SocketCanPort& port, std::size_t max,
                           std::chrono::milliseconds timeout = 2000ms) {
  std::vector<Frame> got;
  std::array<Frame, 32> buf{};
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (got.size() < max) {
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= 0ms) break;
    const std::size_t want = std::min(buf.size(), max - got.size());
    const std::size_t n = port.poll_wait(std::span<Frame>(buf.data(), want), left);
    for (std::size_t i = 0; i < n; ++i) got.push_back(buf[i]);
  }
  return got;
}

// Drains what is there now, without waiting.
std::vector<Frame> drain(SocketCanPort& port) {
  std::vector<Frame> got;
  std::array<Frame, 32> buf{};
  for (std::size_t n = port.poll(buf); n > 0; n = port.poll(buf))
    got.insert(got.end(), buf.begin(), buf.begin() + static_cast<long>(n));
  return got;
}

std::string describe(const Frame& f) {
  std::array<char, kCandumpLineMax> line{};
  std::size_t n = 0;
  if (format_candump(f, "x", line, n) != Status::kOk) return "<invalid frame>";
  return std::string(line.data(), n);
}

// ---------------------------------------------------------------- child processes
// Started with posix_spawnp and ended by their own pid only.
std::string find_program(const char* name) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/bin:/bin");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const std::string p = dir + "/" + name;
    if (access(p.c_str(), X_OK) == 0) return p;
  }
  return {};
}

pid_t spawn(const std::vector<std::string>& args, const std::string& stdout_path = {}) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (!stdout_path.empty()) {
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, stdout_path.c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
  }
  pid_t pid = -1;
  if (posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

int wait_exit(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int run(const std::vector<std::string>& args) {
  const pid_t pid = spawn(args);
  return pid < 0 ? -1 : wait_exit(pid);
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string temp_path(const char* name) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir != nullptr ? dir : "/tmp") + "/" + name;
}

// ---------------------------------------------------------------- fixture
class SocketCan : public ::testing::Test {
 protected:
  void SetUp() override {
    const Status s = a.open(kBus);
    LWRCTL_REQUIRE(s == Status::kOk, "no SocketCAN interface " << kBus << " (open: " << to_string(s)
                                                               << ", errno " << a.last_errno()
                                                               << ")");
    ASSERT_EQ(b.open(kBus), Status::kOk);
  }
  SocketCanPort a;
  SocketCanPort b;
};

}  // namespace

TEST_F(SocketCan, ClassicFramesBothWaysInOrderNeverOwn) {
  const std::vector<Frame> from_a = {
      classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}),
      classic(0x000, {}),
      classic(0x7FF, {1, 2, 3, 4, 5, 6, 7, 8}),
      classic(0x1234567, {0x55}, /*extended=*/true),
      classic(0x1FFFFFFF, {9, 8, 7, 6, 5, 4, 3, 2}, true),
  };
  Frame remote{};
  ASSERT_EQ(make_remote(0x321, 6, remote), Status::kOk);
  std::vector<Frame> sent = from_a;
  sent.push_back(remote);
  for (const Frame& f : sent) ASSERT_EQ(a.send(f), Status::kOk) << describe(f);
  const std::uint64_t before_b = realtime_ns();
  ASSERT_EQ(b.send(classic(0x456, {0xA5, 0x5A})), Status::kOk);

  const std::vector<Frame> at_b = receive(b, sent.size());
  ASSERT_EQ(at_b.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_TRUE(same_content(at_b[i], sent[i]))
        << i << ": got " << describe(at_b[i]) << " sent " << describe(sent[i]);
    EXPECT_GT(at_b[i].timestamp_ns, 0u);
  }
  EXPECT_TRUE(at_b.back().rtr());
  EXPECT_EQ(at_b.back().len, 6);

  // A sees B's frame and none of its own (CAN_RAW_RECV_OWN_MSGS is off).
  const std::vector<Frame> at_a = receive(a, 1);
  ASSERT_EQ(at_a.size(), 1u);
  EXPECT_TRUE(same_content(at_a[0], classic(0x456, {0xA5, 0x5A})));
  EXPECT_GE(at_a[0].timestamp_ns, before_b);
  EXPECT_TRUE(drain(a).empty());

  EXPECT_EQ(a.counters().tx_frames, sent.size());
  EXPECT_EQ(a.counters().rx_frames, 1u);
  EXPECT_EQ(b.counters().rx_frames, sent.size());
  EXPECT_EQ(b.counters().tx_frames, 1u);
  EXPECT_EQ(a.counters().tx_dropped + b.counters().tx_dropped + b.counters().rx_overflow, 0u);
  EXPECT_EQ(a.bus_state(), BusState::kErrorActive);
}

TEST_F(SocketCan, FdFramesEveryLengthBothWays) {
  ASSERT_TRUE(a.fd_enabled()) << kBus << " should have MTU 72 (CAN FD)";
  std::vector<Frame> sent;
  const std::array<std::size_t, 16> lengths = {0, 1,  2,  3,  4,  5,  6,  7,
                                               8, 12, 16, 20, 24, 32, 48, 64};
  for (std::size_t i = 0; i < lengths.size(); ++i) {
    sent.push_back(fd(static_cast<std::uint32_t>(0x100 + i), lengths[i], /*brs=*/i % 2 == 0,
                      /*extended=*/i % 3 == 0, static_cast<std::uint8_t>(i)));
  }
  for (const Frame& f : sent) ASSERT_EQ(a.send(f), Status::kOk) << describe(f);
  std::vector<Frame> at_b = receive(b, sent.size());
  ASSERT_EQ(at_b.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i) {
    EXPECT_TRUE(same_content(at_b[i], sent[i]))
        << "got " << describe(at_b[i]) << " sent " << describe(sent[i]);
    EXPECT_TRUE(at_b[i].fd());
    EXPECT_EQ(at_b[i].brs(), i % 2 == 0);
  }
  // And back, mixed with a classic frame: each keeps its format.
  const Frame back_fd = fd(0x1ABCDEF, 64, true, true, 0x40);
  const Frame back_classic = classic(0x7E5, {1, 2, 3});
  ASSERT_EQ(b.send(back_fd), Status::kOk);
  ASSERT_EQ(b.send(back_classic), Status::kOk);
  const std::vector<Frame> at_a = receive(a, 2);
  ASSERT_EQ(at_a.size(), 2u);
  EXPECT_TRUE(same_content(at_a[0], back_fd)) << describe(at_a[0]);
  EXPECT_TRUE(same_content(at_a[1], back_classic)) << describe(at_a[1]);
  EXPECT_FALSE(at_a[1].fd());
}

TEST_F(SocketCan, ClassicOnlyPortNeitherSendsNorSeesFd) {
  SocketCanOptions classic_only;
  classic_only.fd = false;
  SocketCanPort c;
  ASSERT_EQ(c.open(kBus, classic_only), Status::kOk);
  EXPECT_FALSE(c.fd_enabled());
  EXPECT_EQ(c.send(fd(0x200, 12, false)), Status::kUnsupported);
  EXPECT_EQ(c.counters().tx_dropped, 1u);
  EXPECT_EQ(c.counters().tx_frames, 0u);

  ASSERT_EQ(a.send(fd(0x201, 16, true)), Status::kOk);
  ASSERT_EQ(a.send(classic(0x202, {7})), Status::kOk);
  const std::vector<Frame> at_c = receive(c, 2, 500ms);
  ASSERT_EQ(at_c.size(), 1u) << "the kernel gives FD frames only to CAN_RAW_FD_FRAMES sockets";
  EXPECT_EQ(at_c[0].id, 0x202u);
  EXPECT_EQ(receive(b, 2).size(), 2u);  // the FD port saw both
}

TEST_F(SocketCan, KernelFiltersMatchTheHalsSemantics) {
  const std::array<Filter, 2> filters = {Filter{0x100, 0x7F0, false},
                                         Filter{0x1234567, 0x1FFFFFFF, true}};
  ASSERT_EQ(b.set_filters(filters), Status::kOk);
  std::vector<Frame> all;
  for (std::uint32_t id = 0x0F8; id < 0x118; ++id)
    all.push_back(classic(id, {static_cast<std::uint8_t>(id)}));
  all.push_back(classic(0x100, {1}, /*extended=*/true));  // IDE differs: rejected
  all.push_back(classic(0x1234567, {2}, true));
  all.push_back(classic(0x1234566, {3}, true));
  all.push_back(fd(0x105, 24, true));  // FD frames are filtered the same way
  std::vector<Frame> expected;
  for (const Frame& f : all) {
    bool pass = false;
    for (const Filter& flt : filters) pass = pass || filter_matches(flt, f);
    if (pass) expected.push_back(f);
  }
  ASSERT_EQ(expected.size(), 16u + 1u + 1u);
  for (const Frame& f : all) ASSERT_EQ(a.send(f), Status::kOk);
  const Frame marker = classic(0x10F, {0xFF});  // passes: the end of the burst
  ASSERT_EQ(a.send(marker), Status::kOk);
  expected.push_back(marker);

  const std::vector<Frame> got = receive(b, expected.size() + 1, 1000ms);
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < got.size(); ++i)
    EXPECT_TRUE(same_content(got[i], expected[i])) << describe(got[i]);
  // The kernel drops the rest before the socket: nothing to count (port contract: 0).
  EXPECT_EQ(b.counters().filtered, 0u);

  // Too many: refused, the old filters stay.
  std::array<Filter, kMaxFilters + 1> many{};
  EXPECT_EQ(b.set_filters(many), Status::kNoSpace);
  ASSERT_EQ(a.send(classic(0x300, {4})), Status::kOk);
  ASSERT_EQ(a.send(marker), Status::kOk);
  std::vector<Frame> after = receive(b, 2, 500ms);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_EQ(after[0].id, 0x10Fu);

  // None: everything again.
  ASSERT_EQ(b.set_filters({}), Status::kOk);
  ASSERT_EQ(a.send(classic(0x300, {5})), Status::kOk);
  after = receive(b, 1);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_EQ(after[0].id, 0x300u);
}

TEST_F(SocketCan, FiltersSetBeforeOpenApply) {
  SocketCanPort c;
  const std::array<Filter, 1> only = {Filter{0x42, 0x7FF, false}};
  ASSERT_EQ(c.set_filters(only), Status::kOk);
  ASSERT_EQ(c.open(kBus), Status::kOk);
  ASSERT_EQ(a.send(classic(0x41, {1})), Status::kOk);
  ASSERT_EQ(a.send(classic(0x42, {2})), Status::kOk);
  const std::vector<Frame> got = receive(c, 2, 500ms);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].id, 0x42u);
}

TEST_F(SocketCan, OverflowCounterCountsEveryFrameTheKernelDropped) {
  SocketCanOptions tiny;
  tiny.receive_buffer_bytes = 1;  // the kernel raises it to its minimum: a few frames
  SocketCanPort slow;
  ASSERT_EQ(slow.open(kBus, tiny), Status::kOk);
  // 150 frames overflow `slow` many times over and fit the default buffer of B.
  constexpr std::uint32_t kFlood = 150;
  for (std::uint32_t i = 0; i < kFlood; ++i) {
    ASSERT_EQ(
        a.send(classic(0x500, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)})),
        Status::kOk);
  }
  const std::vector<Frame> kept = drain(slow);
  ASSERT_GT(kept.size(), 0u);
  ASSERT_LT(kept.size(), kFlood) << "the receive buffer should have overflowed";
  // SO_RXQ_OVFL reports the drops with the next frame that arrives.
  ASSERT_EQ(a.send(classic(0x501, {0xEE})), Status::kOk);
  const std::vector<Frame> last = receive(slow, 1);
  ASSERT_EQ(last.size(), 1u);
  EXPECT_EQ(last[0].id, 0x501u);
  const Counters c = slow.counters();
  EXPECT_GT(c.rx_overflow, 0u);
  EXPECT_EQ(c.rx_frames, kept.size() + 1);
  EXPECT_EQ(c.rx_frames + c.rx_overflow, kFlood + 1)
      << "every frame is either received or counted as dropped";
  // The older frames are the ones kept, as a FIFO does: 0, 1, 2, ... in order.
  for (std::size_t i = 0; i < kept.size(); ++i)
    EXPECT_EQ(kept[i].data[0], static_cast<std::uint8_t>(i));
  // A port that kept up lost nothing.
  EXPECT_EQ(drain(b).size(), kFlood + 1);
  EXPECT_EQ(b.counters().rx_overflow, 0u);
}

TEST_F(SocketCan, TimestampsAreKernelRealtimeMonotonicAndBetweenSendAndPoll) {
  constexpr std::size_t kCount = 50;
  const std::uint64_t t0 = realtime_ns();
  for (std::size_t i = 0; i < kCount; ++i)
    ASSERT_EQ(a.send(classic(0x600, {static_cast<std::uint8_t>(i)})), Status::kOk);
  const std::vector<Frame> got = receive(b, kCount);
  const std::uint64_t t1 = realtime_ns();
  ASSERT_EQ(got.size(), kCount);
  for (std::size_t i = 0; i < kCount; ++i) {
    EXPECT_GE(got[i].timestamp_ns, t0) << i;
    EXPECT_LE(got[i].timestamp_ns, t1) << i;
    if (i > 0) {
      EXPECT_GE(got[i].timestamp_ns, got[i - 1].timestamp_ns) << i;
    }
  }
  SocketCanOptions no_stamps;
  no_stamps.timestamps = false;
  SocketCanPort c;
  ASSERT_EQ(c.open(kBus, no_stamps), Status::kOk);
  ASSERT_EQ(a.send(classic(0x601, {1})), Status::kOk);
  const std::vector<Frame> plain = receive(c, 1);
  ASSERT_EQ(plain.size(), 1u);
  EXPECT_EQ(plain[0].timestamp_ns, 0u);
}

TEST_F(SocketCan, FullQueueIsQueueFullAtOnceAndOnlyAcceptedFramesGoOut) {
  // vcan1: 4 frames/s behind a queue of 10 classic frames (vm-init.sh); vcan itself
  // never refuses a frame, whatever its txqueuelen (its qdisc is noqueue).
  SocketCanPort tx;
  SocketCanPort rx;
  LWRCTL_REQUIRE(tx.open(kSlowBus) == Status::kOk, "no slow bus " << kSlowBus);
  ASSERT_EQ(rx.open(kSlowBus), Status::kOk);
  constexpr std::uint8_t kAttempts = 80;
  std::vector<std::uint8_t> accepted;
  std::uint32_t full = 0;
  const auto start = std::chrono::steady_clock::now();
  for (std::uint8_t i = 0; i < kAttempts; ++i) {
    const Status s = tx.send(classic(0x700, {i}));
    if (s == Status::kOk) {
      accepted.push_back(i);
    } else {
      ASSERT_EQ(s, Status::kQueueFull) << "errno " << tx.last_errno();
      ++full;
    }
  }
  const auto took = std::chrono::steady_clock::now() - start;
  EXPECT_GT(full, 0u) << "the queue of " << kSlowBus << " never filled";
  EXPECT_GT(accepted.size(), 0u);
  EXPECT_EQ(tx.last_errno(), ENOBUFS);
  EXPECT_EQ(tx.counters().tx_frames, accepted.size());
  EXPECT_EQ(tx.counters().tx_dropped, full);
  EXPECT_EQ(tx.error_stats().queue_full, full);
  // Waiting for room would take 250 ms per refused frame: 80 attempts within 5 s
  // means none was waited on (a bound, not a latency figure).
  EXPECT_LT(took, 5s);
  // Other sockets on the host see a frame when it is queued, so the receiver has
  // exactly the accepted ones, in order, and none of the refused.
  const std::vector<Frame> got = receive(rx, kAttempts, 500ms);
  ASSERT_EQ(got.size(), accepted.size());
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i].data[0], accepted[i]);
  // Transient: as the bucket drains (a frame every 250 ms) the port sends again.
  Status again = Status::kQueueFull;
  for (int i = 0; i < 40 && again == Status::kQueueFull; ++i) {
    std::this_thread::sleep_for(50ms);
    again = tx.send(classic(0x701, {0}));
  }
  EXPECT_EQ(again, Status::kOk);
}

TEST_F(SocketCan, InterfaceDownIsBusOffStatusAndEndsAWaitOnce) {
  const std::string ip = find_program("ip");
  LWRCTL_REQUIRE(!ip.empty(), "no ip (iproute2)");
  ASSERT_EQ(run({ip, "link", "add", "dev", "vcan9", "type", "vcan"}), 0);
  SocketCanPort p;
  const Status opened = p.open("vcan9");  // down: binding works, sending does not
  Status down = Status::kOk;
  Status up = Status::kBusy;
  bool woke_on_down = true;
  int down_errno = 0;
  bool waited_again = true;
  std::chrono::steady_clock::duration second_wait{};
  if (opened == Status::kOk) {
    down = p.send(classic(0x10, {1}));
    if (run({ip, "link", "set", "vcan9", "up"}) == 0) up = p.send(classic(0x10, {2}));
    // Going down while the port waits: the wait ends with the error, which it clears,
    // so the next wait waits (no spinning on a dead interface).
    if (run({ip, "link", "set", "vcan9", "down"}) == 0) {
      woke_on_down = p.wait(10s);
      down_errno = p.last_errno();
      const auto t0 = std::chrono::steady_clock::now();
      waited_again = p.wait(100ms);
      second_wait = std::chrono::steady_clock::now() - t0;
    }
  }
  EXPECT_EQ(run({ip, "link", "del", "dev", "vcan9"}), 0);
  ASSERT_EQ(opened, Status::kOk);
  EXPECT_EQ(down, Status::kBusOff);
  EXPECT_EQ(up, Status::kOk);
  EXPECT_EQ(p.counters().tx_dropped, 1u);
  EXPECT_EQ(p.counters().tx_frames, 1u);
  EXPECT_FALSE(woke_on_down);
  EXPECT_EQ(down_errno, ENETDOWN);
  EXPECT_FALSE(waited_again);
  EXPECT_GE(second_wait, 100ms);
}

TEST_F(SocketCan, ErrorFramesDriveBusStateAndAreNotData) {
  // vcan has no controller: can-utils' cansend injects the error frames a CAN driver
  // would send (linux/can/error.h: class in the id with CAN_ERR_FLAG 0x20000000).
  const std::string cansend = find_program("cansend");
  LWRCTL_REQUIRE(!cansend.empty(), "no cansend (can-utils)");
  SocketCanOptions deaf;
  deaf.error_frames = false;
  SocketCanPort ignorant;
  ASSERT_EQ(ignorant.open(kBus, deaf), Status::kOk);
  std::array<Frame, 8> buf{};
  const auto inject = [&](const char* frame) {
    ASSERT_EQ(run({cansend, kBus, frame}), 0) << frame;
    // The frame is there once poll_wait sees the socket readable; it returns 0 (no data).
    ASSERT_TRUE(b.wait(2s)) << frame;
    EXPECT_EQ(b.poll(buf), 0u) << frame << ": an error frame is not data";
  };
  // CAN_ERR_CRTL | CAN_ERR_CNT, data[1] = CAN_ERR_CRTL_TX_PASSIVE, TEC 128, REC 5.
  inject("20000204#0020000000008005");
  EXPECT_EQ(b.bus_state(), BusState::kErrorPassive);
  EXPECT_EQ(b.error_stats().tx_error_counter, 128);
  EXPECT_EQ(b.error_stats().rx_error_counter, 5);
  EXPECT_EQ(b.send(classic(0x11, {1})), Status::kOk);  // passive still sends
  // CAN_ERR_BUSOFF: nothing is sent until the controller restarts.
  inject("20000040#0000000000000000");
  EXPECT_EQ(b.bus_state(), BusState::kBusOff);
  EXPECT_EQ(b.send(classic(0x11, {2})), Status::kBusOff);
  EXPECT_EQ(b.counters().tx_dropped, 1u);
  // CAN_ERR_CRTL with CAN_ERR_CRTL_RX_OVERFLOW: the controller lost a frame.
  inject("20000004#0001000000000000");
  EXPECT_EQ(b.counters().rx_overflow, 1u);
  EXPECT_EQ(b.bus_state(), BusState::kBusOff) << "an overflow report says nothing of the state";
  // CAN_ERR_RESTARTED: error active, counters cleared, sending again.
  inject("20000100#0000000000000000");
  EXPECT_EQ(b.bus_state(), BusState::kErrorActive);
  EXPECT_EQ(b.error_stats().tx_error_counter, 0);
  EXPECT_EQ(b.send(classic(0x11, {3})), Status::kOk);
  EXPECT_EQ(b.error_stats().error_frames, 4u);
  EXPECT_EQ(b.error_stats().bus_off, 1u);
  EXPECT_EQ(b.error_stats().restarts, 1u);
  EXPECT_EQ(b.counters().rx_frames, 0u);

  // The port without the error filter saw none of it; A saw B's two data frames only.
  EXPECT_EQ(ignorant.bus_state(), BusState::kErrorActive);
  EXPECT_EQ(drain(ignorant).size(), 2u);
  EXPECT_EQ(ignorant.error_stats().error_frames, 0u);
  const std::vector<Frame> at_a = receive(a, 3, 500ms);
  ASSERT_EQ(at_a.size(), 2u);
  EXPECT_EQ(at_a[0].data[0], 1);
  EXPECT_EQ(at_a[1].data[0], 3);
}

TEST_F(SocketCan, CansendFramesReachThePort) {
  const std::string cansend = find_program("cansend");
  LWRCTL_REQUIRE(!cansend.empty(), "no cansend (can-utils)");
  ASSERT_EQ(run({cansend, kBus, "123#DEADBEEF"}), 0);
  ASSERT_EQ(run({cansend, kBus, "1BADCAFE#0102"}), 0);
  ASSERT_EQ(run({cansend, kBus,
                 "321##1"
                 "00112233445566778899AABB"}),
            0);  // FD, BRS, 12 bytes
  ASSERT_EQ(run({cansend, kBus, "7FF#R3"}), 0);
  const std::vector<Frame> got = receive(b, 4);
  ASSERT_EQ(got.size(), 4u);
  EXPECT_TRUE(same_content(got[0], classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}))) << describe(got[0]);
  EXPECT_TRUE(same_content(got[1], classic(0x1BADCAFE, {0x01, 0x02}, true))) << describe(got[1]);
  Frame fd12{};
  ASSERT_EQ(make_fd(0x321,
                    std::vector<std::uint8_t>{0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88,
                                              0x99, 0xAA, 0xBB},
                    fd12, true),
            Status::kOk);
  EXPECT_TRUE(same_content(got[2], fd12)) << describe(got[2]);
  Frame rtr{};
  ASSERT_EQ(make_remote(0x7FF, 3, rtr), Status::kOk);
  EXPECT_TRUE(same_content(got[3], rtr)) << describe(got[3]);
}

TEST_F(SocketCan, CandumpSeesTheFramesThePortSends) {
  const std::string candump = find_program("candump");
  LWRCTL_REQUIRE(!candump.empty(), "no candump (can-utils)");
  const std::string log = temp_path("candump-port.log");
  const pid_t dump = spawn({candump, "-L", kBus}, log);
  ASSERT_GT(dump, 0);
  // candump binds its socket some time after the spawn: send a sync frame until it
  // shows in the log, then the frames under test.
  const Frame sync = classic(0x7F0, {0x5C});
  bool ready = false;
  for (int i = 0; i < 500 && !ready; ++i) {  // 10 s: candump loads over 9p, on a busy host
    ASSERT_EQ(a.send(sync), Status::kOk);
    std::this_thread::sleep_for(20ms);
    ready = read_file(log).find("7F0#5C") != std::string::npos;
  }
  const std::vector<Frame> sent = {
      classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}),
      classic(0x1234567, {0x01}, true),
      fd(0x456, 64, true, false, 3),
      fd(0x1ABCDEF, 12, false, true, 9),
  };
  Frame remote{};
  ASSERT_EQ(make_remote(0x55, 2, remote), Status::kOk);
  std::vector<Frame> all = sent;
  all.push_back(remote);
  if (ready) {
    for (const Frame& f : all) EXPECT_EQ(a.send(f), Status::kOk);
    const Frame end = classic(0x7F1, {0xE0});
    EXPECT_EQ(a.send(end), Status::kOk);
    for (int i = 0; i < 500 && read_file(log).find("7F1#E0") == std::string::npos; ++i)
      std::this_thread::sleep_for(20ms);
  }
  kill(dump, SIGTERM);
  wait_exit(dump);
  ASSERT_TRUE(ready) << "candump never logged the sync frame:\n" << read_file(log);

  std::vector<Frame> logged;
  std::istringstream lines(read_file(log));
  for (std::string line; std::getline(lines, line);) {
    Frame f{};
    std::string_view iface;
    ASSERT_EQ(parse_candump(line, f, iface), Status::kOk) << line;
    EXPECT_EQ(iface, kBus);
    if (f.id == 0x7F0 || f.id == 0x7F1) continue;  // sync / end
    EXPECT_GT(f.timestamp_ns, 0u);
    logged.push_back(f);
  }
  ASSERT_EQ(logged.size(), all.size()) << read_file(log);
  for (std::size_t i = 0; i < all.size(); ++i)
    EXPECT_TRUE(same_content(logged[i], all[i]))
        << describe(logged[i]) << " vs " << describe(all[i]);
}

TEST_F(SocketCan, WaitTimesOutAndWakesOnAFrame) {
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(b.wait(50ms));
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 50ms);  // ppoll never returns early
  std::array<Frame, 4> buf{};
  EXPECT_EQ(b.poll_wait(buf, 20ms), 0u);

  std::thread sender([this] {
    std::this_thread::sleep_for(100ms);
    (void)a.send(classic(0x42, {0x42}));
  });
  const auto t1 = std::chrono::steady_clock::now();
  const std::size_t n = b.poll_wait(buf, 10s);
  const auto waited = std::chrono::steady_clock::now() - t1;
  sender.join();
  ASSERT_EQ(n, 1u);
  EXPECT_EQ(buf[0].id, 0x42u);
  EXPECT_LT(waited, 10s) << "woken by the frame, not the timeout";
}

TEST_F(SocketCan, OpenRefusesWhatIsNotACanInterface) {
  SocketCanPort p;
  EXPECT_EQ(p.open("lwrctl-none0"), Status::kInvalidArgument);
  EXPECT_EQ(p.last_errno(), ENODEV);
  EXPECT_EQ(p.open("lo"), Status::kInvalidArgument);  // exists, but is not CAN
  EXPECT_FALSE(p.is_open());
  EXPECT_EQ(a.open(kBus), Status::kBusy);
  EXPECT_TRUE(a.is_open());
  EXPECT_EQ(a.close(), Status::kOk);
  EXPECT_EQ(a.close(), Status::kInvalidArgument);
  EXPECT_EQ(a.send(classic(0x1, {})), Status::kInvalidArgument);
  ASSERT_EQ(a.open(kBus), Status::kOk);  // reopened: counters start again
  EXPECT_EQ(a.counters().tx_dropped, 0u);
  EXPECT_EQ(a.send(classic(0x1, {})), Status::kOk);
}

TEST_F(SocketCan, SendPollAndWaitDoNotAllocate) {
  std::array<Frame, 16> buf{};
  const Frame f = fd(0x321, 64, true);
  const Frame g = classic(0x10, {1, 2});  // the helpers build from a vector: outside the scope
  (void)b.poll(buf);  // first calls outside the scope: nothing lazily set up inside
  lwrctl::test::AllocationScope scope;
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(a.send(f), Status::kOk);
    ASSERT_EQ(a.send(g), Status::kOk);
    std::size_t got = 0;
    while (got < 2) got += b.poll_wait(std::span<Frame>(buf.data() + got, buf.size() - got), 1s);
    ASSERT_EQ(got, 2u);
  }
  (void)b.wait(1ms);
  EXPECT_EQ(scope.allocations(), 0u) << lwrctl::test::allocation_counter_mechanism();
}
