// Bounded random-frame fuzz over every decoder and consumer of the hal core: seeded,
// fixed count, fast. No crash (ASan/UBSan preset catches out-of-bounds), every result
// is one of the documented statuses, and the counters add up.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <string_view>

#include "lwrctl/hal/can/candump.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"
#include "lwrctl/hal/cia301/sync.hpp"
#include "lwrctl/hal/cia402/objects.hpp"
#include "lwrctl/hal/cia402/state_machine.hpp"
#include "lwrctl/hal/joint_drives.hpp"

using namespace lwrctl::hal;
using namespace lwrctl::hal::can;
using namespace lwrctl::hal::cia301;

namespace {
constexpr int kFrames = 200000;

// Random frames biased towards the CANopen COB-IDs of node 1..8 so the decoders get
// past their COB-ID check often; lengths, flags and bytes arbitrary (also invalid).
Frame random_frame(std::mt19937& rng) {
  Frame f{};
  const auto r = static_cast<std::uint32_t>(rng());
  static constexpr std::uint32_t kBases[] = {0x000, 0x080, 0x180, 0x200, 0x280, 0x580, 0x600, 0x700};
  if ((r & 3u) != 0) {
    f.id = kBases[(r >> 2) % 8] + ((r >> 5) % 9);
  } else {
    f.id = rng() & 0x1FFFFFFFu;
  }
  const auto fl = static_cast<std::uint32_t>(rng());
  f.flags = static_cast<std::uint8_t>((fl & 0x7u) == 0 ? (fl >> 3) & 0xFFu : 0);
  if ((fl & 0x300u) == 0x300u) f.flags |= flag::kExtended;
  f.len = static_cast<std::uint8_t>((fl >> 12) % 4 == 0 ? rng() % 70 : rng() % 9);
  for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
  return f;
}

bool documented_decode_status(Status s) {
  return s == Status::kOk || s == Status::kWrongCobId || s == Status::kTooShort || s == Status::kTooLong ||
         s == Status::kBadCommand || s == Status::kBadValue || s == Status::kInvalidArgument;
}
}  // namespace

TEST(Fuzz, DecodersNeverCrashAndReportDocumentedStatuses) {
  std::mt19937 rng(20261216u);
  HeartbeatConsumer hb;
  for (std::uint8_t n = 1; n <= 8; ++n) ASSERT_EQ(hb.configure(n, 1000), Status::kOk);
  EmcyConsumer emcy;
  SdoClient sdo;
  PdoMapping map{};
  map.entries[0] = {0x6041, 0, 16};
  map.entries[1] = {0x6064, 0, 32};
  map.entries[2] = {0x6077, 0, 16};
  map.count = 3;
  std::uint32_t hb_ok = 0, hb_bad = 0, emcy_ok = 0, emcy_bad = 0, sdo_done = 0, sdo_started = 0;
  for (int i = 0; i < kFrames; ++i) {
    const Frame f = random_frame(rng);
    const auto now = static_cast<std::uint64_t>(i) * 100u;
    NmtCommand cmd{};
    std::uint8_t node = 0;
    ASSERT_TRUE(documented_decode_status(decode_nmt(f, cmd, node)));
    NmtState st{};
    ASSERT_TRUE(documented_decode_status(decode_heartbeat(f, node, st)));
    std::uint8_t counter = 0;
    ASSERT_TRUE(documented_decode_status(decode_sync(f, counter)));
    Emcy e{};
    ASSERT_TRUE(documented_decode_status(decode_emcy(f, e)));
    std::array<std::uint64_t, 3> v{};
    ASSERT_TRUE(documented_decode_status(decode_pdo(map, f.id, f, v)));
    const Status hs = hb.on_frame(f, now);
    if (hs == Status::kOk) ++hb_ok;
    else if (hs != Status::kWrongCobId) ++hb_bad;
    const Status es = emcy.on_frame(f);
    if (es == Status::kOk) ++emcy_ok;
    else if (es != Status::kWrongCobId) ++emcy_bad;
    (void)hb.check(now);
    if (!sdo.busy()) {
      Frame req{};
      ASSERT_EQ(sdo.start_upload(static_cast<std::uint8_t>(1 + rng() % 8), 0x6041, 0, now, 5000, req), Status::kOk);
      ++sdo_started;
    }
    Frame abort{};
    const SdoRx rx = sdo.on_frame(f, abort);
    if (rx != SdoRx::kIgnored) ++sdo_done;
    if (rx == SdoRx::kProtocolError) {
      ASSERT_EQ(abort.data[0], sdo::kAbort);
    }
    if (sdo.check_timeout(now, abort)) ++sdo_done;
    const auto cw = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
    ASSERT_LE(static_cast<int>(cia402::decode_statusword(cw)), static_cast<int>(cia402::DriveState::kUnknown));
    ASSERT_LE(static_cast<int>(cia402::decode_controlword(cw, f.data[2])), static_cast<int>(cia402::Command::kFaultReset));
    // candump: every valid frame round-trips, every invalid one is refused
    std::array<char, kCandumpLineMax> line{};
    std::size_t n = 0;
    Frame g = f;
    g.timestamp_ns = now * 1000u;
    const Status fs = format_candump(g, "vcan0", line, n);
    ASSERT_EQ(fs == Status::kOk, validate(g) == Status::kOk);
    if (fs == Status::kOk) {
      Frame back{};
      std::string_view iface;
      ASSERT_EQ(parse_candump(std::string_view(line.data(), n), back, iface), Status::kOk);
      ASSERT_TRUE(same_content(g, back));
    } else {
      ASSERT_EQ(fs, Status::kInvalidFrame);
    }
  }
  EXPECT_EQ(hb.rejected(), hb_bad);
  EXPECT_EQ(emcy.rejected(), emcy_bad);
  EXPECT_GT(hb_ok, 0u);
  EXPECT_GT(emcy_ok, 0u);
  EXPECT_GT(hb_bad, 0u);
  // every started transfer ended exactly once, or is the one still running
  EXPECT_EQ(sdo_started, sdo_done + (sdo.busy() ? 1u : 0u));
}

TEST(Fuzz, ParserNeverCrashesOnRandomText) {
  std::mt19937 rng(7u);
  static constexpr char kAlphabet[] = "0123456789ABCDEFabcdefR#(). vcan\n";
  std::array<char, 96> buf{};
  int ok = 0;
  for (int i = 0; i < 50000; ++i) {
    const std::size_t len = rng() % buf.size();
    for (std::size_t k = 0; k < len; ++k) buf[k] = kAlphabet[rng() % (sizeof(kAlphabet) - 1)];
    // half of the lines get a valid prefix so the parser gets deep
    if (i % 2 == 0 && len > 20) {
      const std::string_view prefix = "(1.000000) vcan0 123#";
      for (std::size_t k = 0; k < prefix.size(); ++k) buf[k] = prefix[k];
    }
    Frame f{};
    std::string_view iface;
    const Status s = parse_candump(std::string_view(buf.data(), len), f, iface);
    ASSERT_TRUE(s == Status::kOk || s == Status::kParseError || s == Status::kInvalidFrame);
    if (s == Status::kOk) {
      ++ok;
      ASSERT_EQ(validate(f), Status::kOk);
    }
  }
  EXPECT_GT(ok, 0);
}

TEST(Fuzz, BusCountersAddUp) {
  std::mt19937 rng(99u);
  InprocBus bus;
  std::array<InprocPort*, 4> ports{};
  for (auto& p : ports) p = bus.attach();
  const std::array<Filter, 1> f1 = {{{0x180, 0x780, false}}};
  ASSERT_EQ(ports[3]->set_filters(f1), Status::kOk);
  ASSERT_EQ(bus.add_fault({FaultKind::kDrop, 0x181, false, 0}), Status::kOk);
  ASSERT_EQ(bus.add_fault({FaultKind::kDuplicate, 0x182, false, 0}), Status::kOk);
  std::array<std::uint64_t, 4> sent_ok{}, sent_bad{};
  std::array<std::uint64_t, 4> polled{};
  std::uint64_t delivered = 0;
  std::array<Frame, 16> out{};
  for (int i = 0; i < 20000; ++i) {
    const std::size_t p = rng() % 4;
    const Frame f = random_frame(rng);
    if (ports[p]->send(f) == Status::kOk) ++sent_ok[p];
    else ++sent_bad[p];
    if (rng() % 4 == 0) delivered += bus.deliver(static_cast<std::uint64_t>(i));
    for (std::size_t k = 0; k < 4; ++k) {
      if (rng() % 8 == 0) polled[k] += ports[k]->poll(out);
    }
  }
  delivered += bus.deliver(1u << 30);
  std::uint64_t offered_total = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    const Counters c = ports[k]->counters();
    EXPECT_EQ(c.tx_frames, sent_ok[k]);
    EXPECT_EQ(c.tx_dropped, sent_bad[k]);
    polled[k] += ports[k]->poll(out);
    while (ports[k]->rx_pending() > 0) polled[k] += ports[k]->poll(out);
    EXPECT_EQ(c.rx_frames, polled[k]);
    offered_total += c.rx_frames + c.rx_overflow + c.filtered;
  }
  // every delivered frame was offered to the 3 other ports (none is bus-off)
  EXPECT_EQ(offered_total, delivered * 3u);
  EXPECT_EQ(bus.pending(), 0u);
}

// ------------------------------------------------------------------ JointDrives facade
// The facade in each lifecycle state (reached with a cooperative drive side), then fed
// arbitrary and valid-looking frames (SDO answers, PDOs, EMCY, heartbeats; classic and
// FD; COB-IDs biased to the node ids) interleaved with read() / write() at advancing
// times, occasional lifecycle calls, bus-off of the master's port and time jumps past
// the heartbeat timeout. Checks every call's status against its documentation, the
// state, the feedback, the frames write() sends and the EMCY count.
namespace {
constexpr std::uint64_t kMs = 1'000'000;
constexpr std::uint32_t kRated = 176000;
constexpr int kFacadeIterations = 30000;  // per starting state
constexpr std::size_t kJoints = kJointCount;
constexpr std::uint64_t kHeartbeatNs = 20 * kMs;

JointDrivesConfig facade_config() {
  JointDrivesConfig c = single_bus();
  c.sensor.node = 0;
  for (std::size_t j = 0; j < kJoints; ++j) {
    c.rated_torque_mnm[j] = kRated;
    c.increments_per_rad[j] = 100000.0;
    c.velocity_units_per_rad_s[j] = 1000.0;
  }
  return c;
}

// TPDO1 / TPDO2 as the facade maps them (joint_drives.hpp).
PdoMapping tpdo1_mapping() {
  PdoMapping m{};
  m.entries[0] = {0x6041, 0, 16};
  m.entries[1] = {0x6064, 0, 32};
  m.entries[2] = {0x6077, 0, 16};
  m.count = 3;
  return m;
}
PdoMapping tpdo2_mapping() {
  PdoMapping m{};
  m.entries[0] = {0x606C, 0, 32};
  m.count = 1;
  return m;
}

bool send_failure(Status s) {
  return s == Status::kQueueFull || s == Status::kBusOff || s == Status::kInvalidFrame;
}

bool running(DrivesState s) {
  return s == DrivesState::kInactive || s == DrivesState::kActivating ||
         s == DrivesState::kActive || s == DrivesState::kDeactivating;
}

std::uint16_t le16(const Frame& f, std::size_t at) {
  return static_cast<std::uint16_t>(f.data[at] | (f.data[at + 1] << 8));
}

// Frames that look like what drives send: SDO answers, TPDO1 with meaningful statuswords,
// TPDO2, EMCY, heartbeats, and NMT / SYNC of another master; node ids mostly 1..8, some
// lengths wrong, some frames FD. Valid frames only (the peer's port refuses the others).
Frame valid_looking(std::mt19937& rng) {
  static constexpr std::uint8_t kSdoCs[] = {0x60, 0x43, 0x47, 0x4B, 0x4F,
                                            0x80, 0x20, 0x41, 0x00, 0xC0};
  static constexpr std::uint16_t kIndices[] = {0x6060, 0x1400, 0x1600, 0x1800, 0x1801,
                                               0x1A00, 0x1A01, 0x1017, 0x6041};
  static constexpr std::uint16_t kStatuswords[] = {0x0027, 0x0237, 0x0040, 0x0021, 0x0023, 0x0008,
                                                   0x000F, 0x0007, 0x0000, 0x0250, 0x0637};
  static constexpr std::uint8_t kHeartbeatStates[] = {0x00, 0x04, 0x05, 0x7F};
  static constexpr std::uint8_t kFdLengths[] = {8, 12, 16, 20, 24, 32, 48, 64};
  Frame f{};
  const auto r = static_cast<std::uint32_t>(rng());
  const std::uint32_t node = (r & 0xF0u) != 0 ? 1 + (r >> 8) % 8 : (r >> 8) % 128;
  for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
  const bool wrong_length = rng() % 10 == 0;
  switch (r % 6) {
    case 0:  // SDO answer
      f.id = 0x580 + node;
      f.len = 8;
      f.data[0] =
          rng() % 4 == 0 ? static_cast<std::uint8_t>(rng()) : kSdoCs[rng() % std::size(kSdoCs)];
      f.data[1] = static_cast<std::uint8_t>(kIndices[rng() % std::size(kIndices)] & 0xFF);
      f.data[2] = static_cast<std::uint8_t>(kIndices[rng() % std::size(kIndices)] >> 8);
      f.data[3] = static_cast<std::uint8_t>(rng() % 4);
      if (f.data[0] == sdo::kAbort && rng() % 2 == 0) {
        const auto code =
            static_cast<std::uint32_t>(sdo_abort_table()[rng() % kSdoAbortCount].code);
        for (std::size_t i = 0; i < 4; ++i)
          f.data[4 + i] = static_cast<std::uint8_t>(code >> (8 * i));
      }
      break;
    case 1: {  // TPDO1
      f.id = cob::kTpdo1Base + node;
      f.len = 8;
      const std::uint16_t sw = rng() % 5 == 0 ? static_cast<std::uint16_t>(rng())
                                              : kStatuswords[rng() % std::size(kStatuswords)];
      f.data[0] = static_cast<std::uint8_t>(sw & 0xFF);
      f.data[1] = static_cast<std::uint8_t>(sw >> 8);
      break;
    }
    case 2:  // TPDO2
      f.id = cob::kTpdo1Base + cob::kPdoStep + node;
      f.len = 4;
      break;
    case 3:  // EMCY
      f.id = 0x080 + (node == 0 ? 1 : node);
      f.len = 8;
      break;
    case 4:  // heartbeat / boot-up
      f.id = 0x700 + node;
      f.len = 1;
      f.data[0] = rng() % 4 == 0 ? static_cast<std::uint8_t>(rng()) : kHeartbeatStates[rng() % 4];
      break;
    default:  // another master's NMT or SYNC
      f.id = rng() % 2 == 0 ? 0x000u : 0x080u;
      f.len = static_cast<std::uint8_t>(f.id == 0 ? 2u : rng() % 2);
      break;
  }
  if (wrong_length) f.len = static_cast<std::uint8_t>(rng() % 9);
  if (rng() % 10 == 0) {  // the same content as an FD frame
    f.flags = static_cast<std::uint8_t>(flag::kFd | (rng() % 2 == 0 ? flag::kBrs : 0));
    if (f.len > 8 || rng() % 2 == 0) f.len = kFdLengths[rng() % std::size(kFdLengths)];
  }
  return f;
}

double random_torque(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  switch (rng() % 16) {
    case 0:
      return std::numeric_limits<double>::quiet_NaN();
    case 1:
      return (rng() % 2 == 0 ? 1.0 : -1.0) * std::numeric_limits<double>::infinity();
    case 2:
      return 1e4 * u(rng);  // beyond INTEGER16 per mille of 176 N m from 5767 N m
    case 3:
      return std::numeric_limits<double>::denorm_min();
    case 4:
      return -0.0;
    default:
      return 100.0 * u(rng);
  }
}

struct FacadeStats {
  std::array<std::uint32_t, 8> states_seen{};
  std::array<std::uint32_t, 8> errors_seen{};
  std::uint32_t reads_fresh{0}, non_finite{0}, clamped{0}, bus_off_results{0}, torque_frames{0};
  std::uint32_t frames_injected{0}, frames_refused{0};
};

class FacadeFuzz {
 public:
  explicit FacadeFuzz(std::uint32_t seed) : rng_(seed) {
    for (std::size_t j = 0; j < kJoints; ++j) dsm_[j].on_event(cia402::DriveEvent::kSelfTestDone);
  }

  // Brings the facade into `target` with a cooperative drive side and no noise.
  void reach(DrivesState target) {
    if (target == DrivesState::kUnconfigured) return;
    ASSERT_EQ(jd_.init(*master_, facade_config()), Status::kOk);
    initialized_ = true;
    if (target == DrivesState::kInitialized) return;
    ASSERT_EQ(jd_.configure(now_), Status::kOk);
    if (target == DrivesState::kConfiguring) return;
    ASSERT_TRUE(calm_until(DrivesState::kInactive, 2000)) << static_cast<int>(jd_.error());
    if (target == DrivesState::kInactive) return;
    ASSERT_EQ(jd_.activate(now_), Status::kOk);
    if (target == DrivesState::kActivating) return;
    ASSERT_TRUE(calm_until(DrivesState::kActive, 100));
    if (target == DrivesState::kActive) return;
    if (target == DrivesState::kDeactivating) {
      ASSERT_EQ(jd_.deactivate(now_), Status::kOk);
      return;
    }
    // kError: the drives fall silent past the heartbeat timeout.
    for (int i = 0; i < 200 && jd_.state() != DrivesState::kError; ++i)
      iteration(false, false, false);
    ASSERT_EQ(jd_.state(), DrivesState::kError);
    ASSERT_EQ(jd_.error(), DrivesError::kHeartbeatLost);
  }

  // Alternating calm and noisy phases: in calm ones the drive side always answers and
  // only valid EMCYs are injected, so a configuration (161 SDO round trips) and an
  // activation can complete; in noisy ones the drive side sometimes stays silent, and
  // anything is injected, the master's port goes bus-off, time jumps past the timeouts.
  void fuzz(int iterations) {
    for (int i = 0; i < iterations && !::testing::Test::HasFatalFailure(); ++i) {
      const bool noisy = i % 600 >= 400;
      iteration(!noisy || rng_() % 8 != 0, noisy, true);
    }
  }

  // After the fuzz, with a healthy port and a cooperative drive side: a running phase
  // ends (a transfer left unanswered by the fuzz may still time out), then the facade
  // accepts configure() and reaches kInactive (unless it was never initialized).
  void recovers() {
    master_->set_bus_state(can::BusState::kErrorActive);
    if (!initialized_) return;
    for (std::size_t j = 0; j < kJoints; ++j) silent_until_[j] = 0;
    if (jd_.state() == DrivesState::kActive || jd_.state() == DrivesState::kActivating) {
      ASSERT_EQ(jd_.deactivate(now_), Status::kOk);
    }
    // A deactivation towards drives the fuzz left in pre-operational (no TPDOs) ends only
    // with the activate timeout, 1 s.
    for (int i = 0; i < 1500 && (jd_.state() == DrivesState::kConfiguring ||
                                 jd_.state() == DrivesState::kDeactivating);
         ++i) {
      iteration(true, false, false);
    }
    ASSERT_EQ(jd_.configure(now_), Status::kOk) << static_cast<int>(jd_.state());
    ASSERT_TRUE(calm_until(DrivesState::kInactive, 2000))
        << static_cast<int>(jd_.state()) << " error " << static_cast<int>(jd_.error());
  }

  [[nodiscard]] const FacadeStats& stats() const { return stats_; }

 private:
  bool calm_until(DrivesState s, int max_iterations) {
    for (int i = 0; i < max_iterations && jd_.state() != s && !::testing::Test::HasFatalFailure();
         ++i) {
      iteration(true, false, false);
    }
    return jd_.state() == s;
  }

  // One control cycle with everything around it; `cooperative`: the drive side answers;
  // `noisy`: random frames, bus-off, time jumps; `lifecycle`: random lifecycle calls.
  void iteration(bool cooperative, bool noisy, bool lifecycle) {
    // Time: mostly one cycle, sometimes the same instant, late, or past every timeout.
    const auto t = static_cast<std::uint32_t>(rng_() % 200);
    now_ += t == 0           ? std::uint64_t{0}
            : t < 4 && noisy ? 150 * kMs
            : t < 20         ? (rng_() % 3000) * std::uint64_t{1000}
                             : kMs;
    // Injected frames, counting the valid EMCYs the master will receive.
    const std::size_t n = noisy ? rng_() % 6 : (rng_() % 4 == 0 ? 1 : 0);
    std::uint32_t emcy_sent = 0;
    for (std::size_t k = 0; k < n; ++k) {
      Frame f{};
      if (!noisy) {
        f.id = 0x080 + 1 + rng_() % 8;
        f.len = 8;
        for (std::size_t b = 0; b < 8; ++b) f.data[b] = static_cast<std::uint8_t>(rng_());
      } else {
        f = rng_() % 2 == 0 ? random_frame(rng_) : valid_looking(rng_);
      }
      if (peer_->send(f) == Status::kOk) {
        ++stats_.frames_injected;
        Emcy e{};
        // The facade consumes the EMCYs of its own nodes (1-7); others count as unknown.
        if (decode_emcy(f, e) == Status::kOk && e.node >= 1 && e.node <= kJoints) ++emcy_sent;
      } else {
        ++stats_.frames_refused;
      }
    }
    // Before init() the facade has no port and reads nothing.
    if (initialized_ && master_->bus_state() != can::BusState::kBusOff) expected_emcy_ += emcy_sent;
    (void)bus_.deliver(now_);

    // read()
    const Status rs = jd_.read(now_, fb_);
    if (initialized_) {
      ASSERT_TRUE(rs == Status::kOk || send_failure(rs)) << to_string(rs);
    } else {
      ASSERT_EQ(rs, Status::kBadCommand);
    }
    if (rs == Status::kBusOff) ++stats_.bus_off_results;
    check_state_and_feedback();
    if (fb_.fresh != 0) ++stats_.reads_fresh;

    if (lifecycle) lifecycle_call();
    if (noisy && rng_() % 200 == 0) master_->set_bus_state(can::BusState::kBusOff);
    if (master_->bus_state() == can::BusState::kBusOff && rng_() % 10 == 0) {
      master_->set_bus_state(can::BusState::kErrorActive);
    }

    // write()
    std::array<double, kJoints> torque{};
    for (double& x : torque) x = random_torque(rng_);
    const DrivesState before = jd_.state();
    const bool bus_off = master_->bus_state() == can::BusState::kBusOff;
    const Status ws = jd_.write(now_, torque);
    ASSERT_TRUE(ws == Status::kOk || ws == Status::kNonFinite || ws == Status::kClamped ||
                send_failure(ws))
        << to_string(ws);
    if (ws == Status::kNonFinite) ++stats_.non_finite;
    if (ws == Status::kClamped) ++stats_.clamped;
    if (ws == Status::kBusOff) ++stats_.bus_off_results;
    check_state_and_feedback();

    // What write() sent, at the drive side.
    (void)bus_.deliver(now_);
    const std::size_t rpdos = drive_side(cooperative, before, torque);
    if (::testing::Test::HasFatalFailure()) return;
    if (!configured_ || before == DrivesState::kUnconfigured ||
        before == DrivesState::kInitialized || before == DrivesState::kConfiguring) {
      ASSERT_EQ(rpdos, 0u) << static_cast<int>(before);
      ASSERT_EQ(ws, Status::kOk);
    } else if (bus_off) {
      ASSERT_EQ(rpdos, 0u);
      ASSERT_EQ(ws, Status::kBusOff);
      ASSERT_EQ(jd_.state(), DrivesState::kError);
      ASSERT_EQ(jd_.error(), DrivesError::kPortError);
    } else {
      ASSERT_EQ(rpdos, kJoints) << static_cast<int>(before);
      // The first joint's torque status (joint_drives.hpp: kNonFinite / kClamped).
      Status expected = Status::kOk;
      for (std::size_t j = 0; j < kJoints && before == DrivesState::kActive; ++j) {
        std::int16_t pm = 0;
        const Status s = cia402::torque_to_per_mille(torque[j], kRated, pm);
        if (s != Status::kOk && expected == Status::kOk) expected = s;
      }
      ASSERT_EQ(ws, expected);
    }
    std::uint32_t emcy_counted = 0;
    for (std::uint8_t node = 1; node < 128; ++node) emcy_counted += jd_.emcy().count(node);
    ASSERT_EQ(emcy_counted, expected_emcy_);
  }

  void check_state_and_feedback() {
    const DrivesState s = jd_.state();
    ASSERT_LE(static_cast<int>(s), static_cast<int>(DrivesState::kError));
    ASSERT_LE(static_cast<int>(jd_.error()), static_cast<int>(DrivesError::kNodeNotOperational));
    ++stats_.states_seen[static_cast<std::size_t>(s)];
    ++stats_.errors_seen[static_cast<std::size_t>(jd_.error())];
    if (s == DrivesState::kError) {
      ASSERT_NE(jd_.error(), DrivesError::kNone);
    }
    if (running(s)) configured_ = true;
    if (!initialized_) {
      ASSERT_EQ(s, DrivesState::kUnconfigured);
    }
    for (std::size_t j = 0; j < kJoints; ++j) {
      ASSERT_TRUE(std::isfinite(fb_.q[j]) && std::isfinite(fb_.qd[j]) && std::isfinite(fb_.tau[j]))
          << j;
      ASSERT_LE(static_cast<int>(fb_.drive[j]), static_cast<int>(cia402::DriveState::kUnknown));
      ASSERT_LE(std::fabs(fb_.tau[j]),
                32768.0 * kRated / 1e6);  // INTEGER16 per mille of the rated torque
      // In kActive after read(), every drive reported operation enabled (else kDriveFault).
      if (s == DrivesState::kActive) {
        ASSERT_EQ(fb_.drive[j], cia402::DriveState::kOperationEnabled) << j;
      }
    }
    ASSERT_EQ(fb_.fresh & ~((1u << kJoints) - 1u), 0u);
  }

  // The documented results of the lifecycle calls, from the state before the call.
  void lifecycle_call() {
    const DrivesState s = jd_.state();
    const bool bus_off = master_->bus_state() == can::BusState::kBusOff;
    const auto r = static_cast<std::uint32_t>(rng_() % 100);
    if (r == 0) {
      const bool allowed =
          s == DrivesState::kInitialized || s == DrivesState::kInactive || s == DrivesState::kError;
      const Status st = jd_.configure(now_);
      ASSERT_EQ(st, !allowed  ? Status::kBadCommand
                    : bus_off ? Status::kBusOff
                              : Status::kOk)
          << static_cast<int>(s);
      if (st == Status::kBusOff) ++stats_.bus_off_results;
    } else if (r < 4) {
      ASSERT_EQ(jd_.activate(now_),
                s == DrivesState::kInactive ? Status::kOk : Status::kBadCommand);
    } else if (r == 4) {
      const bool allowed =
          configured_ &&
          (s == DrivesState::kActive || s == DrivesState::kActivating || s == DrivesState::kError);
      ASSERT_EQ(jd_.deactivate(now_), allowed ? Status::kOk : Status::kBadCommand)
          << static_cast<int>(s);
    } else if (r == 5) {
      // A drive drops out for a while (no heartbeat, no PDOs), or faults.
      const std::size_t j = rng_() % kJoints;
      if (rng_() % 2 == 0) {
        silent_until_[j] = now_ + (rng_() % 300) * kMs;
      } else {
        dsm_[j].on_event(
            cia402::DriveEvent::kFault);  // fault reaction, then fault: a reset clears it
        dsm_[j].on_event(cia402::DriveEvent::kFaultReactionDone);
      }
    }
    check_state_and_feedback();
  }

  // Receives what the master sent since the last call: checks the RPDOs of the last
  // write() (zero torque unless it was called in kActive; in kActive the torque of
  // torque_to_per_mille) and, if `cooperative`, answers as 7 CiA 402 drives would.
  // Returns the number of RPDOs received.
  std::size_t drive_side(bool cooperative, DrivesState before,
                         const std::array<double, kJoints>& torque) {
    std::size_t rpdos = 0;
    std::array<Frame, 64> rx{};
    const std::size_t n = peer_->poll(rx);
    EXPECT_LT(n, rx.size());
    for (std::size_t i = 0; i < n; ++i) {
      const Frame& f = rx[i];
      NmtCommand cmd{};
      std::uint8_t target = 0;
      std::uint8_t counter = 0;
      if (decode_nmt(f, cmd, target) == Status::kOk) {
        for (std::size_t j = 0; j < kJoints; ++j) {
          if (target != 0 && target != j + 1) continue;
          if (cmd == NmtCommand::kStart)
            nmt_[j] = NmtState::kOperational;
          else if (cmd == NmtCommand::kStop)
            nmt_[j] = NmtState::kStopped;
          else
            nmt_[j] = NmtState::kPreOperational;
        }
      } else if (decode_sync(f, counter) == Status::kOk) {
        if (cooperative) send_tpdos();
      } else if (f.id > 0x200 && f.id <= 0x200 + kJoints) {
        ++rpdos;
        const std::size_t j = f.id - 0x201;
        EXPECT_EQ(f.len, 4);
        cw_[j] = le16(f, 0);
        const auto pm = static_cast<std::int16_t>(le16(f, 2));
        if (before == DrivesState::kActive) {
          std::int16_t expected = 0;
          (void)cia402::torque_to_per_mille(torque[j], kRated, expected);
          EXPECT_EQ(pm, expected) << j << " torque " << torque[j];
          stats_.torque_frames += pm != 0 ? 1u : 0u;
        } else {
          EXPECT_EQ(pm, 0) << "torque outside kActive, state " << static_cast<int>(before);
        }
      } else if (f.id > 0x600 && f.id <= 0x600 + kJoints && f.len == 8 &&
                 f.data[0] != sdo::kAbort) {
        const std::size_t j = f.id - 0x601;
        if (cooperative && now_ >= silent_until_[j]) {
          Frame a{};
          a.id = 0x580 + f.id - 0x600;
          a.len = 8;
          a.data[0] = 0x60;  // initiate download response
          for (std::size_t b = 1; b < 4; ++b) a.data[b] = f.data[b];
          if (f.data[0] == 0x40 && f.data[1] == 0x00 && f.data[2] == 0x10) {  // upload of 0x1000
            a.data[0] = 0x43;                                                // expedited, 4 bytes
            a.data[4] = 0x92;  // 0x00020192: CiA 402 servo drive
            a.data[5] = 0x01;
            a.data[6] = 0x02;
          }
          send_peer(a);
        }
      }
    }
    if (cooperative) send_heartbeats();
    return rpdos;
  }

  void send_tpdos() {
    static const PdoMapping t1 = tpdo1_mapping();
    static const PdoMapping t2 = tpdo2_mapping();
    for (std::size_t j = 0; j < kJoints; ++j) {
      if (nmt_[j] != NmtState::kOperational || now_ < silent_until_[j]) continue;
      dsm_[j].on_controlword(cw_[j]);
      const std::array<std::uint64_t, 3> v1 = {dsm_[j].statusword(),
                                               static_cast<std::uint32_t>(rng_()),
                                               static_cast<std::uint16_t>(rng_())};
      const std::array<std::uint64_t, 1> v2 = {static_cast<std::uint32_t>(rng_())};
      Frame f{};
      ASSERT_EQ(encode_pdo(t1, cob::kTpdo1Base + static_cast<std::uint32_t>(j + 1), v1, f),
                Status::kOk);
      send_peer(f);
      ASSERT_EQ(encode_pdo(t2, cob::kTpdo1Base + cob::kPdoStep + static_cast<std::uint32_t>(j + 1),
                           v2, f),
                Status::kOk);
      send_peer(f);
    }
  }

  void send_heartbeats() {
    for (std::size_t j = 0; j < kJoints; ++j) {
      if (now_ < next_heartbeat_[j] || now_ < silent_until_[j]) continue;
      Frame f{};
      ASSERT_EQ(encode_heartbeat(static_cast<std::uint8_t>(j + 1), nmt_[j], f), Status::kOk);
      send_peer(f);
      next_heartbeat_[j] = now_ + kHeartbeatNs;
    }
  }

  void send_peer(const Frame& f) { ASSERT_EQ(peer_->send(f), Status::kOk); }

  std::mt19937 rng_;
  InprocBus bus_;
  InprocPort* master_ = bus_.attach();
  InprocPort* peer_ = bus_.attach();
  JointDrives jd_;
  JointFeedback fb_{};
  std::uint64_t now_{0};
  bool initialized_{false};
  bool configured_{false};  // the configuration completed once (the facade then drives the RPDOs)
  std::uint32_t expected_emcy_{0};
  std::array<cia402::DriveStateMachine, kJoints> dsm_{};
  std::array<NmtState, kJoints> nmt_{};
  std::array<std::uint16_t, kJoints> cw_{};
  std::array<std::uint64_t, kJoints> next_heartbeat_{};
  std::array<std::uint64_t, kJoints> silent_until_{};
  FacadeStats stats_{};
};
}  // namespace

TEST(Fuzz, JointDrivesFacadeInEveryLifecycleState) {
  constexpr DrivesState kStarts[] = {DrivesState::kUnconfigured, DrivesState::kInitialized,
                                     DrivesState::kConfiguring,  DrivesState::kInactive,
                                     DrivesState::kActivating,   DrivesState::kActive,
                                     DrivesState::kDeactivating, DrivesState::kError};
  FacadeStats total{};
  for (const DrivesState start : kStarts) {
    SCOPED_TRACE(::testing::Message() << "starting state " << static_cast<int>(start));
    FacadeFuzz fz(1000u + static_cast<std::uint32_t>(start));
    fz.reach(start);
    if (HasFatalFailure()) return;
    fz.fuzz(kFacadeIterations);
    if (HasFatalFailure()) return;
    fz.recovers();
    if (HasFatalFailure()) return;
    const FacadeStats& s = fz.stats();
    for (std::size_t i = 0; i < 8; ++i) {
      total.states_seen[i] += s.states_seen[i];
      total.errors_seen[i] += s.errors_seen[i];
    }
    total.reads_fresh += s.reads_fresh;
    total.non_finite += s.non_finite;
    total.clamped += s.clamped;
    total.bus_off_results += s.bus_off_results;
    total.torque_frames += s.torque_frames;
    total.frames_injected += s.frames_injected;
    total.frames_refused += s.frames_refused;
  }
  // The fuzz reached what it is meant to exercise: every lifecycle state, the error
  // kinds a drive side can cause, every write() outcome and torque actually sent.
  for (std::size_t i = 0; i < 8; ++i) EXPECT_GT(total.states_seen[i], 0u) << "state " << i;
  for (const DrivesError e :
       {DrivesError::kSdoAbort, DrivesError::kSdoProtocol, DrivesError::kHeartbeatLost,
        DrivesError::kDriveFault, DrivesError::kPortError}) {
    EXPECT_GT(total.errors_seen[static_cast<std::size_t>(e)], 0u)
        << "error " << static_cast<int>(e);
  }
  EXPECT_GT(total.reads_fresh, 0u);
  EXPECT_GT(total.non_finite, 0u);
  EXPECT_GT(total.clamped, 0u);
  EXPECT_GT(total.bus_off_results, 0u);
  EXPECT_GT(total.torque_frames, 0u);
  EXPECT_GT(total.frames_refused, 0u);  // random_frame() also makes invalid frames
  std::printf("facade fuzz: %u frames injected (%u refused by the port); states seen",
              total.frames_injected, total.frames_refused);
  for (std::size_t i = 0; i < 8; ++i) std::printf(" %u", total.states_seen[i]);
  std::printf("; errors seen");
  for (std::size_t i = 0; i < 8; ++i) std::printf(" %u", total.errors_seen[i]);
  std::printf("\n");
}
