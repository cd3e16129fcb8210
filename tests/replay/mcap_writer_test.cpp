// The replay recorder's events, and the MCAP writer's pieces against the specification's fixed
// points (mcap.dev/spec); the whole file is read back by an independent reader in mcap_test.cjs
// (@mcap/core).
#include "record/mcap_writer.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

#include "lwrctl/sim/plant.hpp"
#include "lwrctl/sim/scenario.hpp"
#include "plant/ground_truth.hpp"
#include "record/replay.hpp"
#include "runs/setup.hpp"

namespace lwrctl::sim {
namespace {

std::uint64_t u64_at(const std::string& s, std::size_t at) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < 8; ++i)
    v |= std::uint64_t{static_cast<std::uint8_t>(s[at + i])} << (8 * i);
  return v;
}
std::uint32_t u32_at(const std::string& s, std::size_t at) {
  return static_cast<std::uint32_t>(u64_at(s + std::string(8, '\0'), at) & 0xFFFFFFFFu);
}
std::uint32_t crc(const std::string& s, std::size_t from, std::size_t to) {
  return crc32_update(0, reinterpret_cast<const std::uint8_t*>(s.data()) + from, to - from);
}

TEST(McapWriter, Crc32CheckValue) {
  // The CRC-32 (ISO-HDLC, as zlib) of "123456789" is 0xCBF43926.
  const std::string s = "123456789";
  EXPECT_EQ(crc(s, 0, s.size()), 0xCBF43926u);
  // Incremental updates give the same value.
  const auto* p = reinterpret_cast<const std::uint8_t*>(s.data());
  EXPECT_EQ(crc32_update(crc32_update(0, p, 4), p + 4, 5), 0xCBF43926u);
}

TEST(McapWriter, FileLayoutFooterAndCrcs) {
  const auto file = std::filesystem::temp_directory_path() / "lwrctl_mcap_writer_test.mcap";
  {
    McapWriter w(file, 64);  // small chunks: several of them
    const auto s = w.add_schema("test.S", R"({"type":"object"})");
    const auto a = w.add_channel("/a", s);
    const auto b = w.add_channel("/b", s);
    for (std::uint64_t k = 0; k < 10; ++k)
      w.write_message(k % 2 ? a : b, 1000 * k, R"({"k":)" + std::to_string(k) + "}");
    w.finish();
    EXPECT_EQ(w.message_count(), 10u);
  }
  std::ifstream in(file, std::ios::binary);
  const std::string f((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::remove(file);
  const std::string magic("\x89MCAP0\r\n", 8);
  ASSERT_GT(f.size(), 2 * magic.size() + 29);
  EXPECT_EQ(f.substr(0, 8), magic);
  EXPECT_EQ(f.substr(f.size() - 8), magic);
  EXPECT_EQ(f[8], '\x01');  // Header first
  // Footer: opcode 0x02, length 20, summary_start, summary_offset_start, summary_crc.
  const std::size_t footer = f.size() - 8 - 29;
  EXPECT_EQ(f[footer], '\x02');
  EXPECT_EQ(u64_at(f, footer + 1), 20u);
  const std::uint64_t summary_start = u64_at(f, footer + 9);
  const std::uint64_t summary_offset_start = u64_at(f, footer + 17);
  ASSERT_LT(summary_start, summary_offset_start);
  ASSERT_LT(summary_offset_start, footer);
  EXPECT_EQ(f[summary_start], '\x03');         // the summary's Schema group
  EXPECT_EQ(f[summary_offset_start], '\x0E');  // Summary Offset records
  EXPECT_EQ(u32_at(f, footer + 25), crc(f, summary_start, footer + 25));
  // Data End (opcode 0x0F, 4 bytes) right before the summary, with the data section's CRC.
  const std::size_t data_end = summary_start - 13;
  EXPECT_EQ(f[data_end], '\x0F');
  EXPECT_EQ(u64_at(f, data_end + 1), 4u);
  EXPECT_EQ(u32_at(f, data_end + 9), crc(f, 0, data_end));
}

// The replay's events past 100 s are at their cycle (times to the microsecond, not 5
// significant digits), and a mode that chatters every cycle keeps the file bounded: the
// first kMaxReplayEvents changes, and the count of the others.
TEST(ReplayRecorder, EventTimesAtTheirCycleAndEventsBounded) {
  const Scenario sc = load_scenario(scenario_path("case1"));
  const RobotDescription desc = load_robot(sc);
  const double dt = 1e-3;
  const PlantOptions po = plant_options(sc, desc, dt);
  Plant plant(desc, po);
  plant.reset(sc.q0, sc.qd0);
  const ControllerSetup ctl = make_controller(sc, RunOptions{}, dt);
  GroundTruth truth(desc, ctl.layout);
  const TruthSample ts = truth.update(plant);
  ReplayRecorder rec(sc, truth.layout(), plant, po, 200.0, dt);
  const Measurement m = plant.measure();
  ControllerReply out;
  const long k0 = 120004;  // t = 120.004 s: 5 significant digits would say 120.00
  const std::size_t n = kMaxReplayEvents + 50;
  for (std::size_t i = 0; i < n; ++i) {
    const long k = k0 + static_cast<long>(i);
    out.mode = i % 2 ? firmware::Mode::kSafeHold : firmware::Mode::kTasks;
    rec.on_step(k, static_cast<double>(k) * dt, m, out, ts, plant);
  }
  EXPECT_EQ(rec.events().size(), kMaxReplayEvents);
  EXPECT_EQ(rec.events_dropped(), 50);
  const nlohmann::json j = nlohmann::json::parse(rec.data_json("t"));
  ASSERT_EQ(j["events"].size(), kMaxReplayEvents);
  EXPECT_DOUBLE_EQ(j["events"][0][0].get<double>(), 120.004);
  EXPECT_DOUBLE_EQ(j["events"][1][0].get<double>(), 120.005);
  EXPECT_EQ(j["events"][1][1].get<int>(), static_cast<int>(firmware::Mode::kSafeHold));
  EXPECT_EQ(j["events_dropped"].get<long>(), 50);
  for (std::size_t i = 1; i < j["t"].size(); ++i)
    EXPECT_GT(j["t"][i].get<double>(), j["t"][i - 1].get<double>()) << i;
}

}  // namespace
}  // namespace lwrctl::sim
