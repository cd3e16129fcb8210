// Bus budget of one 1 ms cycle (issue 9 §3) from the PDO configuration the hal's
// JointDrives facade actually leaves in the emulated drives (plus the sensor's default
// TPDOs and the SYNC): classic CAN and CAN FD, one bus or two.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "emu_rig.hpp"
#include "lwrctl/emulated/bus_budget.hpp"

using namespace emu_test;

namespace {
constexpr double kCycle = 1e-3;
const em::BusTiming kClassic1M{false, 1e6, 1e6};
const em::BusTiming kFd1M5M{true, 1e6, 5e6};

struct Buses {
  std::vector<em::CycleFrame> all, a, b;  // one bus; joints 1-4 / joints 5-7 + sensor
};

Buses configured_frames(Rig& r) {
  std::vector<const em::Node*> all, a, b;
  for (std::size_t j = 0; j < r.drives.size(); ++j) {
    all.push_back(r.drives[j].get());
    (j < 4 ? a : b).push_back(r.drives[j].get());
  }
  all.push_back(r.sensor.get());
  b.push_back(r.sensor.get());
  return {em::cycle_frames(all), em::cycle_frames(a), em::cycle_frames(b)};
}
}  // namespace

TEST(EmulatedBusBudget, FrameLengthFormulas) {
  // Classic, 11-bit id, worst-case stuffing: 47 + 8n + floor((34 + 8n - 1) / 4).
  EXPECT_EQ(em::frame_bits(0, kClassic1M).nominal_bits, 55u);
  EXPECT_EQ(em::frame_bits(4, kClassic1M).nominal_bits, 95u);
  EXPECT_EQ(em::frame_bits(8, kClassic1M).nominal_bits, 135u);
  EXPECT_DOUBLE_EQ(em::frame_bits(8, kClassic1M).seconds, 135e-6);
  // FD: 33 bits at the arbitration rate, the rest at the data rate (docs/hal.md).
  const em::FrameBits fd8 = em::frame_bits(8, kFd1M5M);
  EXPECT_EQ(fd8.nominal_bits, 33u);
  EXPECT_EQ(fd8.data_bits, 114u);
  EXPECT_NEAR(fd8.seconds, 33e-6 + 114 / 5e6, 1e-12);
  EXPECT_EQ(em::frame_bits(0, kFd1M5M).data_bits, 34u);
  EXPECT_EQ(em::frame_bits(64, kFd1M5M).data_bits, 5u + 512u + 129u + 4u + 21u + 7u + 1u);
  EXPECT_EQ(em::fd_length(13), 16u);
}

namespace {
struct Layout {
  const char* name;
  hal::TorqueObject object;
  std::size_t rpdo1, tpdo1, tpdo2;  // bytes per drive
  std::size_t classic_bits;         // one classic bus (the whole cycle)
};
// Per mille: RPDO1 controlword + 0x6071 (4 B), TPDO1 statusword + position + 0x6077
// (8 B), TPDO2 velocity (4 B). Fine: RPDO1 controlword + 0x2071 (6 B), TPDO1 statusword
// + position (6 B), TPDO2 velocity + 0x2077 (8 B): 4 bytes more per drive.
const Layout kLayouts[] = {
    {"per_mille_0x6071", hal::TorqueObject::kTargetTorquePerMille, 4, 8, 4, 2570},
    {"fine_0x2071", hal::TorqueObject::kTargetTorqueFine, 6, 6, 8, 2850},
};
}  // namespace

class EmulatedBusBudgetOf : public ::testing::TestWithParam<Layout> {};

TEST_P(EmulatedBusBudgetOf, ConfigurationFitsOnlyOnTwoFdBuses) {
  const Layout& lay = GetParam();
  Rig r(lay.object);
  r.tool.nmt(c301::NmtCommand::kStart, 8);
  r.bring_up();
  const Buses f = configured_frames(r);
  // SYNC + 7 x (RPDO1, TPDO1, TPDO2) + sensor TPDO1 8 B + TPDO2 5 B.
  ASSERT_EQ(f.all.size(), 1u + 7u * 3u + 2u);
  for (std::uint32_t node = 1; node <= 7; ++node) {
    for (const em::CycleFrame& c : f.all) {
      if (c.id == 0x200 + node) {
        EXPECT_EQ(c.bytes, lay.rpdo1) << node;
      } else if (c.id == 0x180 + node) {
        EXPECT_EQ(c.bytes, lay.tpdo1) << node;
      } else if (c.id == 0x280 + node) {
        EXPECT_EQ(c.bytes, lay.tpdo2) << node;
      }
    }
  }
  struct Row {
    const char* what;
    std::vector<em::CycleFrame>* frames;
    em::BusTiming t;
  };
  Buses g = f;
  const Row rows[] = {
      {"classic 1 Mbit/s, one bus", &g.all, kClassic1M},
      {"classic 1 Mbit/s, bus A (joints 1-4)", &g.a, kClassic1M},
      {"classic 1 Mbit/s, bus B (joints 5-7 + sensor)", &g.b, kClassic1M},
      {"FD 1/5 Mbit/s, one bus", &g.all, kFd1M5M},
      {"FD 1/5 Mbit/s, bus A (joints 1-4)", &g.a, kFd1M5M},
      {"FD 1/5 Mbit/s, bus B (joints 5-7 + sensor)", &g.b, kFd1M5M},
  };
  std::printf(
      "%s:\n| configuration | frames | bits | time (us) | load of 1 ms |\n|---|---|---|---|---|\n",
      lay.name);
  std::vector<em::BusLoad> loads;
  for (const Row& row : rows) {
    const em::BusLoad l = em::bus_load(*row.frames, row.t, kCycle);
    loads.push_back(l);
    std::printf("| %s | %zu | %zu | %.1f | %.1f %% |\n", row.what, l.frames, l.bits, l.seconds * 1e6, 100 * l.load);
  }
  EXPECT_EQ(loads[0].bits, lay.classic_bits);  // docs/hal.md, bus budget table
  // Classic CAN at 1 Mbit/s does not fit, on one bus or on two.
  EXPECT_GT(loads[0].load, 1.0);
  EXPECT_GT(loads[1].load, 1.0);
  EXPECT_GT(loads[2].load, 1.0);
  // One FD bus at 1/5 Mbit/s does not fit in 70 % either: 24 arbitration phases alone
  // take 24 x 33 us at 1 Mbit/s.
  EXPECT_GT(loads[3].load, 0.7);
  // The proposed default: two FD buses at 1/5 Mbit/s, each under 70 % (the fine torque
  // object's 4 more bytes per drive included).
  EXPECT_LT(loads[4].load, 0.7);
  EXPECT_LT(loads[5].load, 0.7);
}

INSTANTIATE_TEST_SUITE_P(TorqueObjects, EmulatedBusBudgetOf, ::testing::ValuesIn(kLayouts),
                         [](const ::testing::TestParamInfo<Layout>& i) {
                           return std::string(i.param.name);
                         });

// The default layout as it runs: two FD buses (hal::JointDrivesConfig{}), the frames of
// one steady-state cycle taken from what each bus delivered, each in its own format.
// Both buses stay under 70 % of 1 ms at 1 / 5 Mbit/s, with the fine torque object (the
// longer of the two).
TEST(EmulatedBusBudget, DefaultTwoFdBusLayoutFitsAsItRuns) {
  TwoBusRig r(hal::TorqueObject::kTargetTorqueFine);
  r.force.force = {1.0, 2.0, 3.0};
  r.bring_up();
  for (int i = 0; i < 30; ++i) (void)r.cycle();  // heartbeats land in some cycles
  for (auto& b : r.buses) b.log.frames.clear();
  (void)r.cycle();  // one cycle: read, write (RPDOs + SYNC), the nodes' TPDOs
  ASSERT_TRUE(r.fb.force_fresh);
  ASSERT_EQ(r.fb.fresh, 0x7F);
  EXPECT_NEAR(r.fb.tip_force[2], 3.0, 1e-3);
  std::printf("| bus | frames | FD+BRS | bits | time (us) | load of 1 ms |\n|---|---|---|---|---|---|\n");
  for (std::size_t b = 0; b < 2; ++b) {
    std::vector<can::Frame> cycle;
    std::size_t fd = 0;
    for (const can::Frame& f : r.buses[b].log.frames) {
      if ((f.id & 0x780u) == 0x700u) continue;  // a heartbeat (20 ms period) is not per cycle
      cycle.push_back(f);
      if (f.fd() && f.brs()) ++fd;
    }
    // Bus 0: SYNC + 4 x (RPDO1, TPDO1, TPDO2); bus 1: SYNC + 3 x 3 + 2 sensor TPDOs.
    EXPECT_EQ(cycle.size(), b == 0 ? 13u : 12u) << b;
    EXPECT_EQ(fd, cycle.size()) << b;  // every PDO and the SYNC as FD with BRS
    const em::BusLoad l = em::bus_load(cycle, 1e6, 5e6, kCycle);
    std::printf("| %zu | %zu | %zu | %zu | %.1f | %.1f %% |\n", b, l.frames, fd, l.bits, l.seconds * 1e6,
                100 * l.load);
    EXPECT_LT(l.load, 0.7) << b;
    // The same frames as classic CAN at 1 Mbit/s would not fit.
    std::vector<can::Frame> classic = cycle;
    for (can::Frame& f : classic) f.flags = 0;
    EXPECT_GT(em::bus_load(classic, 1e6, 1e6, kCycle).load, 1.0) << b;
  }
}
