// The board program's configuration files (issue 20 item 2; docs/boards.md): the
// examples load and say what the compiled-in defaults say; a bad value is named by file
// and key; the ranges are the firmware's configure().
#include "lwrctl/board/config_file.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "controller_file.hpp"
#include "lwrctl/board/arm_bus.hpp"
#include "lwrctl/board/program.hpp"
#include "lwrctl/firmware/paper_cases.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"

namespace board = lwrctl::board;
namespace fw = lwrctl::firmware;
namespace hal = lwrctl::hal;
using nlohmann::json;

namespace {

const std::string kDir = std::string(LWRCTL_SOURCE_DIR) + "/firmware/boards/linux/config/";

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const board::ConfigError& e) {
    return e.what();
  }
  return "";
}

// The example with one change.
json bus_with(const std::function<void(json&)>& change) {
  json j = board::load_json_object(kDir + "bus_two_fd.json");
  change(j);
  return j;
}
std::string bus_error(const json& j) {
  const std::string path = testing::TempDir() + "/bus_test.json";
  std::ofstream(path) << j.dump();
  return error_of([&] { (void)board::load_bus_file(path); });
}
std::string controller_error(const json& j) {
  return error_of([&] { (void)board::load_controller_file<fw::CaseI>("c.json", j); });
}

}  // namespace

// The example bus file is the arm's compiled-in network (two FD buses, the drive data,
// the model's torque limits as rated torques): the same facade configuration.
TEST(BoardConfig, ExampleBusFileIsTheDefaultNetwork) {
  const board::BusFile b = board::load_bus_file(kDir + "bus_two_fd.json");
  board::ArmDrives arm;
  arm.rated_torque = lwrctl::model::nominal_params().tau_max;
  EXPECT_EQ(b.arm.encoder_increments, arm.encoder_increments);
  EXPECT_EQ(b.arm.gear_ratio, arm.gear_ratio);
  EXPECT_EQ(b.arm.rated_torque, arm.rated_torque);
  const hal::JointDrivesConfig d = board::facade_config(arm, board::parse_bus_layout("two-fd"),
                                                        1e-3, hal::TorqueObject::kTargetTorqueFine);
  EXPECT_EQ(b.ifaces, (std::vector<std::string>{"can0", "can1"}));
  EXPECT_EQ(b.facade.node, d.node);
  EXPECT_EQ(b.facade.bus, d.bus);
  EXPECT_EQ(b.facade.pdo_format, d.pdo_format);
  EXPECT_EQ(b.facade.sensor.node, d.sensor.node);
  EXPECT_EQ(b.facade.sensor.bus, d.sensor.bus);
  EXPECT_EQ(b.facade.rated_torque_mnm, d.rated_torque_mnm);
  for (std::size_t j = 0; j < 7; ++j) {
    EXPECT_DOUBLE_EQ(b.facade.increments_per_rad[j], d.increments_per_rad[j]);
    EXPECT_DOUBLE_EQ(b.facade.velocity_units_per_rad_s[j], d.velocity_units_per_rad_s[j]);
  }
  EXPECT_EQ(b.facade.torque_object, d.torque_object);
  EXPECT_EQ(b.facade.cycle_ns, d.cycle_ns);
  EXPECT_EQ(b.facade.heartbeat_timeout_ns, d.heartbeat_timeout_ns);
  EXPECT_EQ(b.facade.sdo_timeout_ns, d.sdo_timeout_ns);
}

// One drive changed in the file (joint 4: node-ID, encoder counts, bus), nothing else:
// its facade entries and its drive data (what the emulated node is built from) move,
// every other value stays the committed file's.
TEST(BoardConfig, OneDriveChangedMovesOnlyThatDrive) {
  const board::BusFile a = board::load_bus_file(kDir + "bus_two_fd.json");
  const std::string path = testing::TempDir() + "/bus_moved.json";
  std::ofstream(path) << bus_with([](json& j) {
                           j["joints"][3]["node_id"] = 12;
                           j["joints"][3]["encoder_counts_per_rev"] = 65536;
                           j["joints"][3]["bus"] = 1;
                         }).dump();
  const board::BusFile b = board::load_bus_file(path);
  for (std::size_t j = 0; j < 7; ++j) {
    const bool moved = j == 3;
    EXPECT_EQ(b.facade.node[j], moved ? 12 : a.facade.node[j]) << j;
    EXPECT_EQ(b.facade.bus[j], moved ? 1 : a.facade.bus[j]) << j;
    EXPECT_EQ(b.arm.encoder_increments[j], moved ? 65536u : a.arm.encoder_increments[j]) << j;
    EXPECT_EQ(b.arm.gear_ratio[j], a.arm.gear_ratio[j]) << j;
    EXPECT_EQ(b.arm.rated_torque[static_cast<Eigen::Index>(j)],
              a.arm.rated_torque[static_cast<Eigen::Index>(j)])
        << j;
    EXPECT_EQ(b.facade.rated_torque_mnm[j], a.facade.rated_torque_mnm[j]) << j;
    EXPECT_DOUBLE_EQ(b.facade.increments_per_rad[j],
                     (moved ? 4.0 : 1.0) * a.facade.increments_per_rad[j])
        << j;
    EXPECT_DOUBLE_EQ(b.facade.increments_per_rad[j], board::increments_per_rad(b.arm, j)) << j;
  }
  EXPECT_EQ(a.arm.encoder_increments[3], 16384u);
  EXPECT_EQ(a.facade.node[3], 4);
  EXPECT_EQ(a.facade.bus[3], 0);
  EXPECT_EQ(b.facade.sensor.node, a.facade.sensor.node);
  EXPECT_EQ(b.facade.sensor.bus, a.facade.sensor.bus);
  EXPECT_EQ(b.ifaces, a.ifaces);
}

// The command-line options beside a bus file: --can renames the buses (same count),
// the wall-clock options override the file's, the drive data stay the file's, and the
// options the file's drive data say are refused.
TEST(BoardConfig, OptionsBesideABusFile) {
  const board::BusFile f = board::load_bus_file(kDir + "bus_two_fd.json");
  auto parse = [&](std::vector<std::string> args) {
    board::BusOptions o;
    for (std::size_t i = 0; i < args.size(); ++i)
      EXPECT_TRUE(board::parse_bus_option(args, i, o)) << args[i];
    o.bus_file = "bus_two_fd.json";
    board::apply_bus_file(o, f);
    return o;
  };
  const board::BusOptions plain = parse({});
  EXPECT_EQ(plain.ifaces, f.ifaces);
  ASSERT_TRUE(plain.facade.has_value());
  EXPECT_EQ(plain.facade->cycle_ns, f.facade.cycle_ns);
  EXPECT_EQ(plain.facade->sdo_timeout_ns, f.facade.sdo_timeout_ns);
  EXPECT_EQ(plain.arm.encoder_increments, f.arm.encoder_increments);
  const board::BusOptions o = parse({"--can", "vcan0,vcan2", "--period-ms", "10",
                                     "--sdo-timeout-ms", "500", "--heartbeat-timeout-ms", "400"});
  EXPECT_EQ(o.ifaces, (std::vector<std::string>{"vcan0", "vcan2"}));
  EXPECT_EQ(o.facade->cycle_ns, 10'000'000u);
  EXPECT_EQ(o.facade->sdo_timeout_ns, 500'000'000u);
  EXPECT_EQ(o.facade->heartbeat_timeout_ns, 400'000'000u);
  EXPECT_EQ(o.facade->node, f.facade.node);
  EXPECT_EQ(o.facade->bus, f.facade.bus);
  EXPECT_EQ(o.facade->torque_object, f.facade.torque_object);
  EXPECT_THROW(parse({"--can", "vcan0"}), std::invalid_argument);
  EXPECT_THROW(parse({"--bus-layout", "one-fd"}), std::invalid_argument);
  EXPECT_THROW(parse({"--torque-object", "per-mille"}), std::invalid_argument);
}

// Per-node heartbeat and SDO timeouts and torque object: the node's value over the
// file-level one, the others keep it; the same ranges as the file-level keys.
TEST(BoardConfig, PerNodeTimeoutsAndTorqueObject) {
  const std::string path = testing::TempDir() + "/bus_per_node.json";
  std::ofstream(path) << bus_with([](json& j) {
                           j["joints"][1]["heartbeat_timeout_ms"] = 250;
                           j["joints"][4]["sdo_timeout_ms"] = 12.5;
                           j["joints"][6]["torque_object"] = "per-mille";
                           j["force_sensor"]["heartbeat_timeout_ms"] = 400;
                           j["force_sensor"]["sdo_timeout_ms"] = 80;
                         }).dump();
  const board::BusFile b = board::load_bus_file(path);
  const hal::JointDrivesConfig& c = b.facade;
  struct Expect {
    std::size_t slot;
    std::uint64_t heartbeat_ns, sdo_ns;
    hal::TorqueObject object;
  };
  constexpr std::uint64_t ms = 1'000'000;
  const auto fine = hal::TorqueObject::kTargetTorqueFine;
  const Expect expect[] = {
      {0, 100 * ms, 50 * ms, fine},
      {1, 250 * ms, 50 * ms, fine},
      {4, 100 * ms, 12'500'000, fine},
      {6, 100 * ms, 50 * ms, hal::TorqueObject::kTargetTorquePerMille},
      {hal::kSensorSlot, 400 * ms, 80 * ms, fine},
  };
  for (const Expect& e : expect) {
    EXPECT_EQ(hal::heartbeat_timeout_of(c, e.slot), e.heartbeat_ns) << e.slot;
    EXPECT_EQ(hal::sdo_timeout_of(c, e.slot), e.sdo_ns) << e.slot;
    EXPECT_EQ(hal::torque_object_of(c, e.slot), e.object) << e.slot;
  }
  // The facade takes the configuration (its own range checks).
  lwrctl::hal::can::InprocBus bus;
  std::array<hal::can::Port*, 2> ports{bus.attach(), bus.attach()};
  hal::JointDrives jd;
  EXPECT_EQ(jd.init(ports, c), hal::Status::kOk);
  // The command line's timeouts replace the file's, the per-node ones too.
  board::BusOptions o;
  const std::vector<std::string> args{"--sdo-timeout-ms", "500", "--heartbeat-timeout-ms", "600"};
  for (std::size_t i = 0; i < args.size(); ++i) ASSERT_TRUE(board::parse_bus_option(args, i, o));
  board::apply_bus_file(o, b);
  for (std::size_t s = 0; s <= hal::kSensorSlot; ++s) {
    EXPECT_EQ(hal::sdo_timeout_of(*o.facade, s), 500 * ms) << s;
    EXPECT_EQ(hal::heartbeat_timeout_of(*o.facade, s), 600 * ms) << s;
  }
  EXPECT_EQ(hal::torque_object_of(*o.facade, 6), hal::TorqueObject::kTargetTorquePerMille);

  struct Bad {
    std::function<void(json&)> change;
    const char* key;
  };
  const Bad bad[] = {
      {[](json& j) { j["joints"][2]["heartbeat_timeout_ms"] = 39; },
       "key 'joints[2].heartbeat_timeout_ms': 39 ms is outside"},  // below 2 x 20 ms
      {[](json& j) { j["joints"][2]["sdo_timeout_ms"] = 0; }, "key 'joints[2].sdo_timeout_ms'"},
      {[](json& j) { j["joints"][3]["torque_object"] = "nm"; }, "key 'joints[3].torque_object'"},
      {[](json& j) { j["force_sensor"]["torque_object"] = "fine"; },
       "key 'force_sensor.torque_object': unknown key"},
      {[](json& j) { j["force_sensor"]["sdo_timeout_ms"] = "50"; },
       "key 'force_sensor.sdo_timeout_ms': expected a number"},
  };
  for (const Bad& x : bad) {
    const std::string e = bus_error(bus_with(x.change));
    EXPECT_NE(e.find(x.key), std::string::npos) << "got: " << e;
  }
}

TEST(BoardConfig, BadBusFilesNameTheKey) {
  struct Case {
    std::function<void(json&)> change;
    const char* key;
  };
  const Case cases[] = {
      {[](json& j) { j["joints"][5]["node_id"] = 5; }, "key 'joints[5].node_id': node-ID 5 twice"},
      {[](json& j) { j["joints"][2]["bus"] = 2; }, "key 'joints[2].bus'"},
      {[](json& j) { j["joints"][0].erase("gear_ratio"); }, "key 'joints[0].gear_ratio': missing"},
      {[](json& j) { j["joints"][0]["gear_ratio"] = "160"; },
       "key 'joints[0].gear_ratio': expected a whole number"},
      // 0x6091 is two UNSIGNED32 (motor revolutions : shaft revolutions, sub 2 = 1).
      {[](json& j) { j["joints"][0]["gear_ratio"] = 160.5; },
       "key 'joints[0].gear_ratio': expected a whole number"},
      {[](json& j) { j["joints"][3]["encoder_counts_per_rev"] = 0; },
       "key 'joints[3].encoder_counts_per_rev'"},
      {[](json& j) { j["joints"][6]["rated_torque_nm"] = 0; }, "key 'joints[6].rated_torque_nm'"},
      {[](json& j) { j["buses"][1].erase("data_bitrate"); }, "key 'buses[1].data_bitrate'"},
      {[](json& j) { j["fd"] = false; }, "key 'buses[0].data_bitrate': a classic bus"},
      {[](json& j) { j["sync_period_ms"] = 0; }, "key 'sync_period_ms'"},
      {[](json& j) { j["torque_object"] = "nm"; }, "key 'torque_object'"},
      {[](json& j) { j["joints"].erase(6); }, "key 'joints': expected an array of 7"},
      {[](json& j) { j["sdo_timout_ms"] = 50; }, "key 'sdo_timout_ms': unknown key"},
      {[](json& j) { j["buses"][1]["interface"] = "can0"; }, "key 'buses[1].interface'"},
      {[](json& j) { j["buses"][0]["sample_point"] = 0.3; }, "key 'buses[0].sample_point'"},
      {[](json& j) { j["buses"][1]["data_sample_point"] = 875; },
       "key 'buses[1].data_sample_point'"},
      // The default consumer timeout (100 ms) below two producer periods (CiA 301).
      {[](json& j) {
         j["heartbeat_producer_ms"] = 1000;
         j.erase("heartbeat_timeout_ms");
       },
       "key 'heartbeat_timeout_ms': missing: the default 100 ms is below 2 x"},
      // A whole number beyond a signed long is out of range, not -1.
      {[](json& j) { j["joints"][3]["encoder_counts_per_rev"] = 18446744073709551615ull; },
       "key 'joints[3].encoder_counts_per_rev': 18446744073709551615 is outside"},
  };
  for (const Case& c : cases) {
    const std::string e = bus_error(bus_with(c.change));
    EXPECT_NE(e.find("bus_test.json: "), std::string::npos) << e;
    EXPECT_NE(e.find(c.key), std::string::npos) << "got: " << e;
  }
}

// What the JSON reader refuses before any key is read: a key given twice in one object
// (nlohmann's parser would keep the last), and a directory in place of the file.
TEST(BoardConfig, DuplicateKeysAndDirectoriesAreBadFiles) {
  std::ifstream in(kDir + "bus_two_fd.json");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string path = testing::TempDir() + "/bus_dup.json";
  std::ofstream(path) << "{\"sync_period_ms\": 1," << text.substr(text.find('{') + 1);
  std::string e = error_of([&] { (void)board::load_bus_file(path); });
  EXPECT_NE(e.find("key 'sync_period_ms': given twice"), std::string::npos) << e;
  // Nested: the path names the object.
  std::ofstream(path) << R"({"a": [{"b": 1}, {"c": {"d": 1, "d": 2}}]})";
  e = error_of([&] { (void)board::load_json_object(path); });
  EXPECT_NE(e.find("key 'a[1].c.d': given twice"), std::string::npos) << e;
  e = error_of([&] { (void)board::load_bus_file(testing::TempDir()); });
  EXPECT_NE(e.find("is a directory"), std::string::npos) << e;
}

// The command line's interface names and heartbeat timeout follow the bus file's rules.
TEST(BoardConfig, CommandLineBusOptionsFollowTheFilesRules) {
  const board::BusFile f = board::load_bus_file(kDir + "bus_two_fd.json");
  auto parse = [&](std::vector<std::string> args, bool with_file) {
    board::BusOptions o;
    for (std::size_t i = 0; i < args.size(); ++i) (void)board::parse_bus_option(args, i, o);
    if (with_file) {
      o.bus_file = "bus_two_fd.json";
      board::apply_bus_file(o, f);
    } else {
      board::check_bus_options(o);
    }
  };
  EXPECT_NO_THROW(parse({"--can", "vcan0,vcan2"}, true));
  EXPECT_NO_THROW(parse({"--can", "vcan0,vcan2", "--heartbeat-timeout-ms", "40"}, false));
  for (const bool file : {true, false}) {
    EXPECT_THROW(parse({"--can", "vcan0,vcan0"}, file), std::invalid_argument);
    EXPECT_THROW(parse({"--can", "vcan0,interface_name_16"}, file), std::invalid_argument);
    // 20 ms is the producer time (file and default): a consumer must wait two.
    EXPECT_THROW(parse({"--can", "vcan0,vcan2", "--heartbeat-timeout-ms", "20"}, file),
                 std::invalid_argument);
  }
}

// The bit rates and sample points per bus, for bitrates.hpp (tenths of a percent).
TEST(BoardConfig, BitRatesAndSamplePoints) {
  const std::string path = testing::TempDir() + "/bus_rates.json";
  std::ofstream(path) << bus_with([](json& j) {
                           j["buses"][1]["bitrate"] = 500000;
                           j["buses"][1]["data_bitrate"] = 2000000;
                           j["buses"][1]["sample_point"] = 0.8;
                           j["buses"][1]["data_sample_point"] = 0.75;
                         }).dump();
  const board::BusFile b = board::load_bus_file(path);
  ASSERT_EQ(b.rates.size(), 2u);
  EXPECT_TRUE(b.fd);
  EXPECT_EQ(b.rates[0].bitrate, 1'000'000u);
  EXPECT_EQ(b.rates[0].data_bitrate, 5'000'000u);
  EXPECT_EQ(b.rates[0].sample_point, 0u);  // not given: the kernel's
  EXPECT_EQ(b.rates[1].bitrate, 500'000u);
  EXPECT_EQ(b.rates[1].data_bitrate, 2'000'000u);
  EXPECT_EQ(b.rates[1].sample_point, 800u);
  EXPECT_EQ(b.rates[1].data_sample_point, 750u);
}

// The example controller file loads; its values reach the Config.
TEST(BoardConfig, ExampleControllerFileLoads) {
  const json j = board::load_json_object(kDir + "controller_case1.json");
  EXPECT_EQ(board::controller_file_stack("x", j), "case1");
  const board::ControllerFile<fw::CaseI> f = board::load_controller_file<fw::CaseI>("x", j);
  const fw::Config<fw::CaseI> c = f.base();
  EXPECT_EQ(f.dt, 1e-3);
  EXPECT_EQ(c.tasks[0].gains.kf_p, 0.08);
  EXPECT_EQ(c.tasks[1].gains.kp[1], 625.0);
  EXPECT_EQ(c.tasks[2].gains.kd[0], 50.0);
  EXPECT_EQ(c.safety.torque_scale, 0.5);
  EXPECT_EQ(c.collision.reaction, fw::CollisionReaction::kStop);
  EXPECT_TRUE(c.collision.enabled);
  EXPECT_EQ(c.sensing.encoder_counts_per_rev, 2621440.0);
  EXPECT_EQ(f.targets.size(), 1u);  // tasks[0].f_d
}

// Out of range: the firmware's configure() refuses, and the key that alone makes it
// refuse is named; types and names are the reader's.
TEST(BoardConfig, BadControllerValuesNameTheKey) {
  const json ok = board::load_json_object(kDir + "controller_case1.json");
  struct Case {
    std::function<void(json&)> change;
    const char* key;
    const char* why;
  };
  const Case cases[] = {
      {[](json& j) {
         j["tasks"][1]["kp"] = {625, 1e9, 0};
       },
       "tasks[1].kp", "configure()"},
      {[](json& j) { j["observer"]["gain"] = 5000; }, "observer.gain", "configure()"},
      {[](json& j) { j["safety"]["torque_scale"] = -1; }, "safety.torque_scale", "configure()"},
      {[](json& j) { j["tasks"][0]["kf_d"] = 1e6; }, "tasks[0].kf_d", "configure()"},
      {[](json& j) { j["null_space"]["damping"] = -2; }, "null_space.damping", "configure()"},
      {[](json& j) { j["loop"]["delay_cycles"] = 7; }, "loop.delay_cycles", "configure()"},
      {[](json& j) { j["dt"] = 0.05; }, "dt", "configure()"},
      {[](json& j) { j["safety"]["torque_scael"] = 0.5; }, "safety.torque_scael", "unknown key"},
      {[](json& j) { j["tasks"].erase(2); }, "tasks", "3 tasks"},
      {[](json& j) { j["observer"]["discretization"] = "rk4"; }, "observer.discretization",
       "expected one of"},
      {[](json& j) {
         j["null_space"]["q_d"] = {0, 1};
       },
       "null_space.q_d", "7 numbers"},
      {[](json& j) { j["collision"]["enabled"] = 1; }, "collision.enabled", "true or false"},
  };
  EXPECT_EQ(controller_error(ok), "");
  for (const Case& c : cases) {
    json j = ok;
    c.change(j);
    const std::string e = controller_error(j);
    EXPECT_EQ(e.rfind("c.json: key '", 0), 0u) << "got: " << e;
    EXPECT_NE(e.find(std::string("'") + c.key + "'"), std::string::npos) << "got: " << e;
    EXPECT_NE(e.find(c.why), std::string::npos) << "got: " << e;
  }
}

// The example EDS files: the emulated nodes' identity (CiA 306 [DeviceInfo], [1000]).
TEST(BoardConfig, EdsIdentity) {
  const board::EdsIdentity d = board::load_eds_identity(kDir + "lwrctl_drive.eds", "bus.json", "k");
  EXPECT_EQ(d.device_type, 0x00020192u);
  EXPECT_EQ(d.vendor, 0x4C575243u);
  EXPECT_EQ(d.product, 0x0192u);
  EXPECT_EQ(d.revision, 0x00010000u);
  const board::EdsIdentity s =
      board::load_eds_identity(kDir + "lwrctl_ft_sensor.eds", "bus.json", "k");
  EXPECT_EQ(s.device_type, 0x00000194u);
  EXPECT_EQ(s.product, 0x0194u);
  // A bus file's `eds` keys, relative to its folder, give the start-up checks.
  json j = board::load_json_object(kDir + "bus_two_fd.json");
  j["joints"][2]["eds"] = kDir + "lwrctl_drive.eds";
  j["force_sensor"]["eds"] = kDir + "lwrctl_ft_sensor.eds";
  const std::string path = testing::TempDir() + "/bus_eds.json";
  std::ofstream(path) << j.dump();
  const board::BusFile b = board::load_bus_file(path);
  ASSERT_EQ(b.identity.size(), 2u);
  EXPECT_EQ(b.identity[0].node, 3);
  EXPECT_EQ(b.identity[0].who, "joint 3");
  EXPECT_EQ(b.identity[0].revision, 0x00010000u);
  EXPECT_EQ(b.identity[1].node, 8);
  EXPECT_EQ(b.identity[1].bus, 1);
  EXPECT_EQ(b.identity[1].device_type, 0x00000194u);
  // Decimal and octal as CiA 306 allows; a $NODEID expression or a missing key is named.
  const std::string eds = testing::TempDir() + "/x.eds";
  std::ofstream(eds) << "[DeviceInfo]\nVendorNumber=1280\nProductNumber=0402\nRevisionNumber=0x10\n"
                        "[1000]\nDefaultValue=$NODEID+0x180\n";
  EXPECT_NE(
      error_of([&] {
        (void)board::load_eds_identity(eds, "bus.json", "joints[1].eds");
      }).find("bus.json: key 'joints[1].eds': " + eds + ": [1000] DefaultValue = '$NODEID+0x180'"),
      std::string::npos);
  std::ofstream(eds) << "[DeviceInfo]\nVendorNumber=1280\nProductNumber=0402\nRevisionNumber=0x10\n"
                        "[1000]\nDefaultValue=0x20192\n";
  const board::EdsIdentity o = board::load_eds_identity(eds, "bus.json", "k");
  EXPECT_EQ(o.vendor, 1280u);
  EXPECT_EQ(o.product, 0402u);
  EXPECT_EQ(o.revision, 0x10u);
  std::ofstream(eds) << "[DeviceInfo]\nVendorNumber=1\n[1000]\nDefaultValue=1\n";
  EXPECT_NE(error_of([&] {
              (void)board::load_eds_identity(eds, "bus.json", "k");
            }).find("[DeviceInfo] ProductNumber missing"),
            std::string::npos);
}

// A fixed target from the file replaces the hold target at the start.
TEST(BoardConfig, FixedTargetsOverTheHoldTargets) {
  json j = board::load_json_object(kDir + "controller_case1.json");
  j["stack"] = "case3";
  j["tasks"] = json::array(
      {json{{"kp", 100}, {"kd", 20}, {"x_d", {-0.5, 0.1, 0.4}}}, json{{"kp", 100}, {"kd", 20}}});
  const auto f = board::load_controller_file<fw::CaseIII>("x", j);
  fw::Config<fw::CaseIII> c = f.base();
  board::hold_targets<fw::CaseIII>(lwrctl::model::nominal_params(), fw::ready_pose(), c);
  const lwrctl::model::Vec3 held = c.tasks[1].target.x_d;
  for (const auto& t : f.targets) t.second(c);
  EXPECT_EQ(c.tasks[0].target.x_d, lwrctl::model::Vec3(-0.5, 0.1, 0.4));
  EXPECT_EQ(c.tasks[1].target.x_d, held);  // not in the file: held
  EXPECT_GT(held.norm(), 0.1);
}

// A Case I controller file's configuration at a start at the ready pose: its base, the
// hold targets there, then the file's targets (as the board program applies them).
fw::Config<fw::CaseI> started_case1(const json& file) {
  const auto f = board::load_controller_file<fw::CaseI>("x", file);
  fw::Config<fw::CaseI> c = f.base();
  board::hold_targets<fw::CaseI>(lwrctl::model::nominal_params(), fw::ready_pose(), c);
  for (const auto& t : f.targets) t.second(c);
  return c;
}

// collision.derived_window_levels (issue 19): the velocity-window test's model term is the
// firmware's velocity_window_model() of the file's window, observer and sensor model, over
// the file's own values; with the window off nothing changes.
TEST(BoardConfig, DerivedWindowLevelsAreTheFirmwaresDerivation) {
  json j = board::load_json_object(kDir + "controller_case1.json");
  j["sensing"]["qd_noise"] = 1e-2;
  j["sensing"]["plausibility"] = true;
  j["collision"]["velocity_window"] = 5;
  j["collision"]["velocity_window_delay"] = 1;
  j["collision"]["velocity_window_margin"] = 0.5;  // replaced
  j["collision"]["derived_window_levels"] = true;
  const fw::Config<fw::CaseI> c = started_case1(j);
  const fw::VelocityWindowModel wm = fw::velocity_window_model(
      c.collision, c.observer.gain, false, fw::ModelUncertainty{}, c.sensing, 1e-3);
  EXPECT_GT(wm.friction(0), 0.5);  // N m: the shoulder's Coulomb reversal
  EXPECT_EQ(c.collision.velocity_window_torque, wm.torque);
  EXPECT_EQ(c.collision.velocity_window_friction, wm.friction);
  EXPECT_EQ(c.collision.velocity_window_margin, wm.margin);
  EXPECT_EQ(c.collision.velocity_window_stop_speed, wm.stop_speed);
  EXPECT_GT(c.collision.velocity_window_stop_speed, 0.05);  // z sigma_qd at 1e-2 rad/s
  json off = j;
  off["collision"]["velocity_window"] = 0;
  EXPECT_EQ(started_case1(off).collision.velocity_window_margin, 0.5);
}

// collision.noise_levels (issue 19): the controller file's levels' noise terms are the
// firmware's derivation from the file's sensor model (derive_detection_levels() on the
// joint-range bound of |M_j,:|), set at every start over the hold targets, the same when
// set twice; through the estimator's filter at the start pose when the file has it on (lower
// than on the measured qd); noise_at_pose false leaves the bound unset, and noise_at_pose
// alone is refused with its key named.
TEST(BoardConfig, NoiseLevelsAreTheFirmwaresDerivation) {
  namespace model = lwrctl::model;
  const model::Params mp = model::nominal_params();
  json j = board::load_json_object(kDir + "controller_case1.json");
  j["sensing"]["q_noise"] = 1e-4;
  j["sensing"]["qd_noise"] = 1e-2;
  j["sensing"]["encoder_counts_per_rev"] = 65536;
  j["collision"]["noise_levels"] = true;
  const fw::Config<fw::CaseI> c = started_case1(j);
  const model::Vec7 bound = fw::inertia_row_bound(mp);
  const fw::DetectionLevels lv = fw::derive_detection_levels(
      fw::CollisionConfig{}, c.sensing, fw::ModelUncertainty{}, false, bound, 1e-3);
  EXPECT_GT(lv.noise.impact(0), 1.0);  // N m: the shoulder's, at 1e-2 rad/s
  EXPECT_EQ(c.collision.residual_noise, lv.noise.residual);
  EXPECT_EQ(c.collision.impact_noise, lv.noise.impact);
  EXPECT_EQ(c.collision.noise_sigmas, lv.sigmas);
  EXPECT_EQ(c.collision.noise_row_bound, bound);
  EXPECT_EQ(c.collision.isolation_level, fw::CollisionConfig{}.isolation_level);
  EXPECT_EQ(fw::isolation_levels(c.collision),
            c.collision.isolation_level + c.collision.isolation_noise_sigmas * lv.noise.residual);
  fw::Config<fw::CaseI> again = c;
  for (const auto& t : board::load_controller_file<fw::CaseI>("x", j).targets) t.second(again);
  EXPECT_EQ(again.collision.impact_noise, c.collision.impact_noise);

  json bound_only = j;
  bound_only["collision"]["noise_at_pose"] = false;
  EXPECT_EQ(started_case1(bound_only).collision.noise_row_bound, model::Vec7::Zero());

  json filtered = j;
  filtered["sensing"]["estimator"] = true;
  const fw::Config<fw::CaseI> e = started_case1(filtered);
  model::Workspace w{};
  model::update_dynamics(mp, w, fw::ready_pose(), model::Vec7::Zero());
  fw::Cholesky<7> F;
  F.compute(w.M);
  const fw::EstimatorNoise est = fw::estimator_noise(e.sensing, w.M, F, 1e-3);
  EXPECT_EQ(e.collision.impact_noise,
            fw::derive_detection_levels(fw::CollisionConfig{}, e.sensing, fw::ModelUncertainty{},
                                        false, bound, 1e-3, &est)
                .noise.impact);
  for (int k = 0; k < 4; ++k) EXPECT_LT(e.collision.impact_noise(k), 0.8 * lv.noise.impact(k));

  json alone = board::load_json_object(kDir + "controller_case1.json");
  alone["collision"]["noise_at_pose"] = true;
  const std::string err = controller_error(alone);
  EXPECT_NE(err.find("'collision.noise_at_pose'"), std::string::npos) << err;
  EXPECT_NE(err.find("noise_levels"), std::string::npos) << err;
}
