// Bounded, seeded fuzz of the emulated nodes' CANopen slave side (sim_host/emulated):
// one drive (node 3) and the force sensor (node 8) on the in-process bus get arbitrary
// frames, one per bus round trip: SDO requests to 0x600 + node with random command bytes,
// indices / sub-indices biased to the objects of the dictionaries and values biased to
// the ranges, NMT commands, SYNCs, RPDOs, arbitrary frames (FD, 29-bit, RTR, any length).
// Checks: only 8-byte requests are answered, exactly once, by a valid expedited response
// or an abort with a code of the server's table (docs/hal.md), the first rows of that
// table exactly, refused downloads change nothing, accepted ones store the value, and
// the nodes' counters (aborts, EMCYs, SYNCs, RPDO length errors, frames sent) add up.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <vector>

#include "emu_rig.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/sync.hpp"

using namespace emu_test;

namespace {

constexpr int kFrames = 300000;

// The abort codes the server sends (docs/hal.md, "SDO server"; node.cpp and drive.cpp).
const std::set<std::uint32_t> kDocumentedAborts = {
    0x05040001, 0x06020000, 0x06090011, 0x06010001, 0x06010000, 0x06010002, 0x06070010, 0x08000022,
    0x06090030, 0x06040041, 0x06040042, 0x06040043, 0x08000000, 0x08000020, 0x06090031,
    0x06090032,
};

bool plain(const can::Frame& f) { return !f.fd() && !f.extended() && !f.rtr(); }

std::int64_t from_raw(std::uint32_t raw, em::DataType t) {
  switch (t) {
    case em::DataType::kU8:
      return raw & 0xFFu;
    case em::DataType::kI8:
      return static_cast<std::int8_t>(raw & 0xFFu);
    case em::DataType::kU16:
      return raw & 0xFFFFu;
    case em::DataType::kI16:
      return static_cast<std::int16_t>(raw & 0xFFFFu);
    case em::DataType::kU32:
      return raw;
    case em::DataType::kI32:
      return static_cast<std::int32_t>(raw);
  }
  return 0;
}

bool index_exists(const em::Node& n, std::uint16_t index) {
  for (const em::Object& o : n.dictionary()) {
    if (o.def.index == index) return true;
  }
  return false;
}

class SdoServerFuzz {
 public:
  explicit SdoServerFuzz(std::uint32_t seed) : rng_(seed) {
    b_.tool.rx.clear();
    before_ = snapshot();
  }

  void run(int frames) {
    for (int i = 0; i < frames && !::testing::Test::HasFatalFailure(); ++i) one_frame();
  }

  void check_totals() {
    const Counts now = snapshot();
    ASSERT_EQ(now.drive_aborts - before_.drive_aborts, aborts_[0]);
    ASSERT_EQ(now.sensor_aborts - before_.sensor_aborts, aborts_[1]);
    ASSERT_EQ(now.drive_emcy - before_.drive_emcy, emcy_[0]);
    ASSERT_EQ(now.sensor_emcy - before_.sensor_emcy, emcy_[1]);
    ASSERT_EQ(now.drive_syncs - before_.drive_syncs, syncs_[0]);
    ASSERT_EQ(now.sensor_syncs - before_.sensor_syncs, syncs_[1]);
    // Every RPDO of the wrong length raised exactly one EMCY 0x8210 / 0x8220.
    ASSERT_EQ(now.drive_length_errors - before_.drive_length_errors, length_emcy_[0]);
    ASSERT_EQ(now.sensor_length_errors - before_.sensor_length_errors, length_emcy_[1]);
    // Every frame the nodes' ports accepted reached the tool; none was refused.
    const can::Counters d = b_.drive_port->counters(), s = b_.sensor_port->counters();
    ASSERT_EQ(d.tx_dropped, 0u);
    ASSERT_EQ(s.tx_dropped, 0u);
    ASSERT_EQ(std::uint64_t{d.tx_frames} + s.tx_frames - before_.tx_frames, received_);
    ASSERT_EQ(b_.tool.port->counters().rx_overflow, 0u);
    // Every object holds a value of its range (SDO checks it, RPDOs saturate).
    for (const em::Node* n : nodes()) {
      for (const em::Object& o : n->dictionary()) {
        ASSERT_GE(o.value, o.def.min) << std::hex << o.def.index << " sub " << int{o.def.sub};
        ASSERT_LE(o.value, o.def.max) << std::hex << o.def.index << " sub " << int{o.def.sub};
      }
    }
    // The fuzz got deep: answers of both kinds from both nodes, and most of the codes.
    EXPECT_GT(uploads_ok_, 1000u);
    EXPECT_GT(downloads_ok_, 1000u);
    EXPECT_GT(aborts_[0], 1000u);
    EXPECT_GT(aborts_[1], 1000u);
    EXPECT_GT(unanswered_,
              1000u);  // short / long / FD / RTR requests, stopped nodes, client aborts
    EXPECT_GT(length_emcy_[0], 0u);
    EXPECT_GT(syncs_[0], 0u);
    EXPECT_EQ(codes_seen_.size(), kDocumentedAborts.size());  // every code of the table
    std::printf(
        "SDO server fuzz: %u uploads, %u downloads accepted, %u + %u aborts, %u requests "
        "unanswered, %zu "
        "of %zu abort codes:",
        uploads_ok_, downloads_ok_, aborts_[0], aborts_[1], unanswered_, codes_seen_.size(),
        kDocumentedAborts.size());
    for (const auto& [c, count] : codes_seen_) std::printf(" %08X x%u", c, count);
    std::printf("\n");
  }

 private:
  struct Counts {
    std::uint32_t drive_aborts, sensor_aborts, drive_emcy, sensor_emcy, drive_syncs, sensor_syncs;
    std::uint32_t drive_length_errors, sensor_length_errors;
    std::uint64_t tx_frames;
  };
  Counts snapshot() const {
    return {
        b_.drive.sdo_aborts_sent(),
        b_.sensor.sdo_aborts_sent(),
        b_.drive.emcy_sent(),
        b_.sensor.emcy_sent(),
        b_.drive.syncs_seen(),
        b_.sensor.syncs_seen(),
        b_.drive.pdo_length_errors(),
        b_.sensor.pdo_length_errors(),
        std::uint64_t{b_.drive_port->counters().tx_frames} + b_.sensor_port->counters().tx_frames};
  }
  std::array<const em::Node*, 2> nodes() const { return {&b_.drive, &b_.sensor}; }
  std::array<std::uint8_t, 2> ids() const { return {b_.dcfg.node, 8}; }

  std::uint32_t u32() { return static_cast<std::uint32_t>(rng_()); }
  std::size_t pick(std::size_t n) { return static_cast<std::size_t>(rng_() % n); }

  // An index / sub-index: mostly an object of `n`, else an existing index with another
  // sub-index, an object of the other node, or anything.
  std::pair<std::uint16_t, std::uint8_t> address(const em::Node& n, const em::Node& other) {
    const auto& od = n.dictionary();
    const std::uint32_t r = u32() % 10;
    if (r < 7) {
      const em::Object& o = od[pick(od.size())];
      return {o.def.index, o.def.sub};
    }
    if (r == 7) return {od[pick(od.size())].def.index, static_cast<std::uint8_t>(u32())};
    if (r == 8) {
      const em::Object& o = other.dictionary()[pick(other.dictionary().size())];
      return {o.def.index, o.def.sub};
    }
    return {static_cast<std::uint16_t>(u32()), static_cast<std::uint8_t>(u32() % 4)};
  }

  // A value for object `o` (if it exists): its limits and just beyond, its default, a
  // value in range, a PDO mapping word naming an object of `n`, the "save" signature.
  std::uint32_t value(const em::Node& n, const em::Object* o, std::uint16_t index,
                      std::uint8_t sub) {
    const std::uint32_t r = u32() % 10;
    const bool mapping = (index >= 0x1600 && index < 0x1800) || (index >= 0x1A00 && index < 0x1C00);
    if (mapping && sub >= 1 && r < 5) {
      const em::Object& m = n.dictionary()[pick(n.dictionary().size())];
      static constexpr std::uint32_t kBits[] = {8, 16, 32, 24, 64};
      return (std::uint32_t{m.def.index} << 16) | (std::uint32_t{m.def.sub} << 8) | kBits[pick(5)];
    }
    if (index == em::od::kStoreParameters && r < 5) return em::od::kSaveSignature;
    if (o == nullptr || r == 9) return u32();
    switch (r) {
      case 0:
        return static_cast<std::uint32_t>(o->def.min);
      case 1:
        return static_cast<std::uint32_t>(o->def.max);
      case 2:
        return static_cast<std::uint32_t>(o->def.min - 1);
      case 3:
        return static_cast<std::uint32_t>(o->def.max + 1);
      case 4:
        return static_cast<std::uint32_t>(o->def.default_value);
      default: {
        std::uniform_int_distribution<std::int64_t> in(o->def.min, o->def.max);
        return static_cast<std::uint32_t>(in(rng_));
      }
    }
  }

  // The standard PDO mapping sequence (CiA 301 §7.5.2.36) for a PDO of the node, one
  // download per call, with k entries naming mappable objects: reaches the mapping
  // checks that random addresses rarely do (direction, length, more than 64 bits).
  struct MappingScript {
    std::uint16_t comm{0};
    std::size_t step{0}, entries{0};
    std::uint32_t cob{0};
  };
  bool script_step(std::size_t k, std::uint16_t& index, std::uint8_t& sub, std::uint32_t& v,
                   std::size_t& size) {
    const em::Node& n = *nodes()[k];
    MappingScript& m = script_[k];
    if (m.comm == 0) {
      static constexpr std::uint16_t kDrivePdos[] = {0x1400, 0x1401, 0x1800, 0x1801};
      m.comm = k == 0 ? kDrivePdos[pick(4)] : static_cast<std::uint16_t>(0x1800 + pick(2));
      m.step = 0;
      m.entries = 1 + pick(4);
      m.cob = static_cast<std::uint32_t>(n.value(m.comm, 1));
    }
    const auto map = static_cast<std::uint16_t>(m.comm + 0x200);
    const std::size_t s = m.step++;
    size = 4;
    if (s == 0 || s == m.entries + 3) {
      index = m.comm;
      sub = 1;
      v = s == 0 ? m.cob | 0x80000000u : m.cob & ~0x80000000u;
      if (s != 0) m.comm = 0;  // done
      return true;
    }
    index = map;
    if (s == 1 || s == m.entries + 2) {
      sub = 0;
      v = s == 1 ? 0u : static_cast<std::uint32_t>(m.entries);
      size = 1;
      return true;
    }
    sub = static_cast<std::uint8_t>(s - 1);
    std::vector<const em::Object*> mappable;
    for (const em::Object& o : n.dictionary()) {
      if (o.def.mappable) mappable.push_back(&o);
    }
    const em::Object& o = *mappable[pick(mappable.size())];
    v = (std::uint32_t{o.def.index} << 16) | (std::uint32_t{o.def.sub} << 8) |
        static_cast<std::uint32_t>(8 * em::byte_size(o.def.type));
    return true;
  }

  can::Frame sdo_request(std::size_t k) {
    const em::Node& n = *nodes()[k];
    const em::Node& other = *nodes()[1 - k];
    can::Frame f{};
    f.id = 0x600u + ids()[k];
    f.len = 8;
    if (script_[k].comm != 0 || u32() % 16 == 0) {
      std::uint16_t index = 0;
      std::uint8_t sub = 0;
      std::uint32_t v = 0;
      std::size_t size = 0;
      if (script_step(k, index, sub, v, size)) {
        f.data[0] = static_cast<std::uint8_t>(0x23 | ((4 - size) << 2));
        f.data[1] = static_cast<std::uint8_t>(index & 0xFF);
        f.data[2] = static_cast<std::uint8_t>(index >> 8);
        f.data[3] = sub;
        for (std::size_t i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(v >> (8 * i));
        return f;
      }
    }
    const auto [index, sub] = address(n, other);
    const em::Object* o = n.find(index, sub);
    const std::size_t size = o != nullptr ? em::byte_size(o->def.type) : 1 + pick(4);
    const std::uint32_t r = u32() % 20;
    std::uint8_t cs = 0;
    if (r < 7)
      cs = static_cast<std::uint8_t>(0x40 | (r == 0 ? u32() & 0x1Fu : 0u));  // upload
    else if (r < 14)
      cs = static_cast<std::uint8_t>(0x23 | ((4 - size) << 2));  // expedited, size
    else if (r == 14)
      cs = 0x22;  // size not indicated
    else if (r == 15)
      cs = static_cast<std::uint8_t>(0x23 | (pick(4) << 2));  // any size
    else if (r == 16)
      cs = static_cast<std::uint8_t>(0x20 | (u32() & 1u));  // segmented
    else if (r == 17)
      cs = 0x80;  // client abort
    else
      cs = static_cast<std::uint8_t>(u32());
    f.data[0] = cs;
    f.data[1] = static_cast<std::uint8_t>(index & 0xFF);
    f.data[2] = static_cast<std::uint8_t>(index >> 8);
    f.data[3] = sub;
    std::uint32_t v = value(n, o, index, sub);
    if (cs == 0x22 && size < 4 && u32() % 2 == 0) v &= (1u << (8 * size)) - 1u;  // fits the type
    for (std::size_t i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(v >> (8 * i));
    // Not an SDO request: other lengths, FD, RTR (no answer, CiA 301 §7.2.4.3).
    const std::uint32_t m = u32() % 16;
    if (m == 0) f.len = static_cast<std::uint8_t>(pick(8));
    if (m == 1) f.flags = can::flag::kFd;
    if (m == 2) {
      f.flags = can::flag::kFd | can::flag::kBrs;
      f.len = 12;
    }
    if (m == 3) f.flags = can::flag::kRtr;
    return f;
  }

  can::Frame other_frame() {
    can::Frame f{};
    for (auto& x : f.data) x = static_cast<std::uint8_t>(u32());
    const std::uint32_t r = u32() % 10;
    static constexpr std::uint8_t kNmt[] = {0x01, 0x02, 0x80, 0x81, 0x82};
    if (r < 3) {  // NMT: start, stop, pre-operational, resets; addressed, broadcast, others
      f.id = 0;
      f.len = u32() % 8 == 0 ? static_cast<std::uint8_t>(pick(9)) : 2;
      f.data[0] = u32() % 8 == 0 ? static_cast<std::uint8_t>(u32()) : kNmt[pick(5)];
      static constexpr std::uint8_t kTargets[] = {0, 3, 8, 5};
      f.data[1] = kTargets[pick(4)];
    } else if (r < 6) {  // SYNC, with a counter, or of a wrong length
      f.id = 0x080;
      f.len = static_cast<std::uint8_t>(u32() % 4 == 0 ? pick(9) : pick(2));
    } else if (r < 9) {  // RPDOs of both nodes' default COB-IDs and around, any length
      static constexpr std::uint32_t kIds[] = {0x203, 0x303, 0x208, 0x183, 0x283, 0x188};
      f.id = kIds[pick(6)];
      f.len = static_cast<std::uint8_t>(u32() % 3 == 0 ? pick(9) : 2);
    } else {  // anything
      f.id = u32() & 0x7FFu;
      f.len = static_cast<std::uint8_t>(pick(9));
      const std::uint32_t k = u32() % 4;
      if (k == 0) {
        f.flags = can::flag::kFd;
        static constexpr std::uint8_t kFd[] = {12, 16, 20, 24, 32, 48, 64};
        f.len = kFd[pick(7)];
      } else if (k == 1) {
        f.flags = can::flag::kExtended;
        f.id = u32() & can::kMaxExtendedId;
      } else if (k == 2) {
        f.flags = can::flag::kRtr;
      }
    }
    return f;
  }

  void one_frame() {
    // The sensor samples whatever the tip force is, also non-finite or beyond its range.
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (double& x : b_.force.force) {
      const std::uint32_t r = u32() % 20;
      x = r == 0   ? std::numeric_limits<double>::quiet_NaN()
          : r == 1 ? 1e6 * u(rng_)
                   : 50.0 * u(rng_);
    }
    const bool sdo = u32() % 10 < 6;
    const std::size_t k = pick(2);
    const can::Frame f = sdo ? sdo_request(k) : other_frame();
    // State before the frame, to judge the answer.
    std::array<cia301_state, 2> st{};
    for (std::size_t i = 0; i < 2; ++i) st[i] = {nodes()[i]->nmt(), nodes()[i]->powered()};
    const std::uint16_t index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
    const std::uint8_t sub = f.data[3];
    const em::Object* obj = sdo ? nodes()[k]->find(index, sub) : nullptr;
    const std::int64_t value_before = obj != nullptr ? obj->value : 0;

    if (b_.tool.port->send(f) != hal::Status::kOk) return;  // invalid frames never reach the bus
    b_.tool.rx.clear();
    b_.run();
    received_ += b_.tool.rx.size();

    std::uint8_t counter = 0;
    const bool sync =
        f.id == 0x080 && plain(f) && c301::decode_sync(f, counter) == hal::Status::kOk;
    std::array<std::size_t, 2> answers{};
    for (const can::Frame& a : b_.tool.rx) {
      ASSERT_TRUE(plain(a) && a.len <= 8)
          << std::hex << a.id;  // the nodes send classic frames only
      for (std::size_t i = 0; i < 2; ++i) {
        const std::uint8_t id = ids()[i];
        if (a.id == 0x580u + id) {
          ++answers[i];
          ASSERT_TRUE(sdo && i == k) << "an SDO answer to something else than an SDO request";
          check_answer(f, a, *nodes()[i], obj, value_before);
        } else if (a.id == 0x080u + id) {
          ASSERT_EQ(a.len, 8);
          ++emcy_[i];
          const auto code = static_cast<std::uint16_t>(a.data[0] | (a.data[1] << 8));
          if (code == 0x8210 || code == 0x8220) ++length_emcy_[i];
        } else if (a.id == 0x700u + id) {
          ASSERT_EQ(a.len, 1);
          ASSERT_TRUE(c301::is_nmt_state(a.data[0])) << int{a.data[0]};
        }
      }
    }
    for (std::size_t i = 0; i < 2; ++i) {
      if (sync && st[i].powered && st[i].nmt != c301::NmtState::kStopped) ++syncs_[i];
      ASSERT_TRUE(nodes()[i]->nmt() == c301::NmtState::kPreOperational ||
                  nodes()[i]->nmt() == c301::NmtState::kOperational ||
                  nodes()[i]->nmt() == c301::NmtState::kStopped)
          << static_cast<int>(nodes()[i]->nmt());
    }
    ASSERT_LE(static_cast<int>(b_.drive.state()), static_cast<int>(c402::DriveState::kUnknown));
    if (!sdo) return;
    // Exactly one answer to an 8-byte classic request (not a client abort) while the node
    // takes part in SDO (pre-operational, operational); none otherwise.
    const bool request = f.len == 8 && plain(f) && f.data[0] != 0x80 && st[k].powered &&
                         st[k].nmt != c301::NmtState::kStopped;
    ASSERT_EQ(answers[k], request ? 1u : 0u) << std::hex << "cs 0x" << int{f.data[0]} << " len "
                                             << std::dec << int{f.len} << " flags " << int{f.flags};
    if (!request) ++unanswered_;
  }

  // One answer `a` to request `f` to node `n` (object `o` before, if it exists).
  void check_answer(const can::Frame& f, const can::Frame& a, const em::Node& n,
                    const em::Object* o, std::int64_t value_before) {
    ASSERT_EQ(a.len, 8);
    ASSERT_EQ(a.data[1], f.data[1]);
    ASSERT_EQ(a.data[2], f.data[2]);
    ASSERT_EQ(a.data[3], f.data[3]);
    const std::uint16_t index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
    const std::uint8_t sub = f.data[3];
    const std::uint8_t cs = f.data[0];
    const auto ccs = static_cast<std::uint8_t>(cs >> 5);
    const bool download = ccs == 1;
    const em::Object* now = n.find(index, sub);
    if (a.data[0] == 0x80) {
      const std::uint32_t code = le32(a, 4);
      ASSERT_TRUE(kDocumentedAborts.count(code) == 1) << std::hex << "0x" << code;
      ++codes_seen_[code];
      ++aborts_[&n == &b_.drive ? 0 : 1];
      // The first rows of the table, in their order.
      if (ccs != 1 && ccs != 2) {
        ASSERT_EQ(code, 0x05040001u);
      } else if (o == nullptr) {
        ASSERT_EQ(code, index_exists(n, index) ? 0x06090011u : 0x06020000u);
      } else if (!download) {
        ASSERT_EQ(o->def.access, em::Access::kWo) << "upload refused with 0x" << std::hex << code;
        ASSERT_EQ(code, 0x06010001u);
      } else if ((cs & 0x02) == 0) {
        ASSERT_EQ(code, 0x06010000u);
      } else if (o->def.access == em::Access::kRo || o->def.access == em::Access::kConst) {
        ASSERT_EQ(code, 0x06010002u);
      }
      if (download && now != nullptr) {
        ASSERT_EQ(now->value, value_before) << "a refused download changed " << std::hex << index;
      }
      return;
    }
    ASSERT_NE(o, nullptr);
    const std::size_t size = em::byte_size(o->def.type);
    if (download) {
      ASSERT_EQ(a.data[0], 0x60);
      ASSERT_EQ(le32(a, 4), 0u);
      ASSERT_TRUE(o->def.access == em::Access::kRw || o->def.access == em::Access::kWo);
      ASSERT_NE(cs & 0x02, 0);  // expedited only
      ASSERT_EQ(now->value, from_raw(le32(f, 4), o->def.type))
          << std::hex << index << " sub " << int{sub};
      ++downloads_ok_;
    } else {
      ASSERT_EQ(ccs, 2);
      ASSERT_EQ(a.data[0], static_cast<std::uint8_t>(0x43 | ((4 - size) << 2)));
      const std::uint32_t mask = size == 4 ? 0xFFFFFFFFu : (1u << (8 * size)) - 1u;
      ASSERT_EQ(le32(a, 4), static_cast<std::uint32_t>(value_before) & mask) << std::hex << index;
      ASSERT_EQ(le32(a, 4) & ~mask, 0u);
      ASSERT_NE(o->def.access, em::Access::kWo);
      ++uploads_ok_;
    }
  }

  struct cia301_state {
    c301::NmtState nmt{};
    bool powered{false};
  };

  std::mt19937 rng_;
  Bench b_;
  Counts before_{};
  std::array<std::uint32_t, 2> aborts_{}, emcy_{}, syncs_{}, length_emcy_{};
  std::uint64_t received_{0};
  std::uint32_t uploads_ok_{0}, downloads_ok_{0}, unanswered_{0};
  std::map<std::uint32_t, std::uint32_t> codes_seen_;
  std::array<MappingScript, 2> script_{};
};

}  // namespace

TEST(EmulatedSdoFuzz, DriveAndSensorAnswerValidResponsesOrDocumentedAborts) {
  SdoServerFuzz fz(20261217u);
  fz.run(kFrames);
  if (HasFatalFailure()) return;
  fz.check_totals();
}
