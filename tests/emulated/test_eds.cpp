// The emulated nodes' dictionaries from the committed CiA 306 EDS files (issue 20 item 2):
// the EDS-built dictionary equals the table the emulator had compiled in (frozen below,
// object by object), a broken EDS is refused naming file, section and line, and an EDS's
// DefaultValue is what an SDO upload from the emulated node returns.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/eds.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"

namespace {
namespace em = lwrctl::emulated;
namespace eds = lwrctl::emulated::eds;
namespace can = lwrctl::hal::can;
using D = em::DataType;
using A = em::Access;

const std::string kDriveEds = std::string(LWRCTL_EDS_DIR) + "/lwrctl_drive.eds";
const std::string kSensorEds = std::string(LWRCTL_EDS_DIR) + "/lwrctl_ft_sensor.eds";

// One value of the dictionary as sim_host/emulated/src/{node,drive,ft_sensor}.cpp had it
// compiled in before the nodes read the EDS (main dbdfb51, DriveConfig{} / SensorConfig{}
// defaults): default = base + node-ID where per_node.
struct Row {
  std::uint16_t index;
  std::uint8_t sub;
  D type;
  A access;
  bool mappable;
  std::int64_t min, max, base;
  bool per_node;
};
const Row kDrive[] = {
    {0x1000, 0, D::kU32, A::kConst, false, 0, 0xFFFFFFFFll, 0x20192ll, false},
    {0x1001, 0, D::kU8, A::kRo, false, 0, 255, 0ll, false},
    {0x1005, 0, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x80ll, false},
    {0x1010, 0, D::kU8, A::kConst, false, 1, 1, 1ll, false},
    {0x1010, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1014, 0, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x80ll, true},
    {0x1017, 0, D::kU16, A::kRw, false, 0, 65535, 0ll, false},
    {0x1018, 0, D::kU8, A::kConst, false, 4, 4, 4ll, false},
    {0x1018, 1, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x4C575243ll, false},
    {0x1018, 2, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x192ll, false},
    {0x1018, 3, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x10000ll, false},
    {0x1018, 4, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0ll, true},
    {0x1400, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x1400, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x200ll, true},
    {0x1400, 2, D::kU8, A::kRw, false, 0, 255, 1ll, false},
    {0x1401, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x1401, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x80000300ll, true},
    {0x1401, 2, D::kU8, A::kRw, false, 0, 255, 1ll, false},
    {0x1600, 0, D::kU8, A::kRw, false, 0, 8, 1ll, false},
    {0x1600, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x60400010ll, false},
    {0x1600, 2, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1600, 3, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1600, 4, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1600, 5, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1600, 6, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1600, 7, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1600, 8, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 0, D::kU8, A::kRw, false, 0, 8, 0ll, false},
    {0x1601, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 2, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 3, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 4, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 5, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 6, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 7, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1601, 8, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1800, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x1800, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x40000180ll, true},
    {0x1800, 2, D::kU8, A::kRw, false, 0, 255, 1ll, false},
    {0x1801, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x1801, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0xC0000280ll, true},
    {0x1801, 2, D::kU8, A::kRw, false, 0, 255, 1ll, false},
    {0x1A00, 0, D::kU8, A::kRw, false, 0, 8, 1ll, false},
    {0x1A00, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x60410010ll, false},
    {0x1A00, 2, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 3, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 4, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 5, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 6, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 7, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 8, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 0, D::kU8, A::kRw, false, 0, 8, 0ll, false},
    {0x1A01, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 2, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 3, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 4, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 5, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 6, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 7, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 8, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x2002, 0, D::kU16, A::kWo, false, 0, 65535, 0ll, false},
    {0x2071, 0, D::kI32, A::kRw, true, -2147483648ll, 2147483647, 0ll, false},
    {0x2077, 0, D::kI32, A::kRo, true, -2147483648ll, 2147483647, 0ll, false},
    {0x6007, 0, D::kI16, A::kRw, false, 0, 3, 2ll, false},
    {0x603F, 0, D::kU16, A::kRo, true, 0, 65535, 0ll, false},
    {0x6040, 0, D::kU16, A::kRw, true, 0, 65535, 0ll, false},
    {0x6041, 0, D::kU16, A::kRo, true, 0, 65535, 0ll, false},
    {0x605A, 0, D::kI16, A::kRw, false, 0, 8, 2ll, false},
    {0x6060, 0, D::kI8, A::kRw, true, -128, 127, 0ll, false},
    {0x6061, 0, D::kI8, A::kRo, true, -128, 127, 0ll, false},
    {0x6064, 0, D::kI32, A::kRo, true, -2147483648ll, 2147483647, 0ll, false},
    {0x606C, 0, D::kI32, A::kRo, true, -2147483648ll, 2147483647, 0ll, false},
    {0x6071, 0, D::kI16, A::kRw, true, -32768, 32767, 0ll, false},
    {0x6072, 0, D::kU16, A::kRw, false, 0, 3000, 0x3E8ll, false},
    {0x6076, 0, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x2AF80ll, false},
    {0x6077, 0, D::kI16, A::kRo, true, -32768, 32767, 0ll, false},
    {0x608F, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x608F, 1, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x4000ll, false},
    {0x608F, 2, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 1ll, false},
    {0x6091, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x6091, 1, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0xA0ll, false},
    {0x6091, 2, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 1ll, false},
    {0x6502, 0, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x200ll, false},
};
const Row kSensor[] = {
    {0x1000, 0, D::kU32, A::kConst, false, 0, 0xFFFFFFFFll, 0x194ll, false},
    {0x1001, 0, D::kU8, A::kRo, false, 0, 255, 0ll, false},
    {0x1005, 0, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x80ll, false},
    {0x1010, 0, D::kU8, A::kConst, false, 1, 1, 1ll, false},
    {0x1010, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1014, 0, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x80ll, true},
    {0x1017, 0, D::kU16, A::kRw, false, 0, 65535, 0ll, false},
    {0x1018, 0, D::kU8, A::kConst, false, 4, 4, 4ll, false},
    {0x1018, 1, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x4C575243ll, false},
    {0x1018, 2, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x194ll, false},
    {0x1018, 3, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0x10000ll, false},
    {0x1018, 4, D::kU32, A::kRo, false, 0, 0xFFFFFFFFll, 0ll, true},
    {0x1800, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x1800, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x40000180ll, true},
    {0x1800, 2, D::kU8, A::kRw, false, 0, 255, 1ll, false},
    {0x1801, 0, D::kU8, A::kConst, false, 2, 2, 2ll, false},
    {0x1801, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x40000280ll, true},
    {0x1801, 2, D::kU8, A::kRw, false, 0, 255, 1ll, false},
    {0x1A00, 0, D::kU8, A::kRw, false, 0, 8, 2ll, false},
    {0x1A00, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x21000120ll, false},
    {0x1A00, 2, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x21000220ll, false},
    {0x1A00, 3, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 4, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 5, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 6, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 7, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A00, 8, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 0, D::kU8, A::kRw, false, 0, 8, 2ll, false},
    {0x1A01, 1, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x21000320ll, false},
    {0x1A01, 2, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0x21010008ll, false},
    {0x1A01, 3, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 4, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 5, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 6, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 7, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x1A01, 8, D::kU32, A::kRw, false, 0, 0xFFFFFFFFll, 0ll, false},
    {0x2100, 0, D::kU8, A::kConst, false, 3, 3, 3ll, false},
    {0x2100, 1, D::kI32, A::kRo, true, -2147483648ll, 2147483647, 0ll, false},
    {0x2100, 2, D::kI32, A::kRo, true, -2147483648ll, 2147483647, 0ll, false},
    {0x2100, 3, D::kI32, A::kRo, true, -2147483648ll, 2147483647, 0ll, false},
    {0x2101, 0, D::kU8, A::kRo, true, 0, 255, 0ll, false},
    {0x2102, 0, D::kU32, A::kRw, false, 1, 2147483647, 0x7A120ll, false},
};

template <std::size_t N>
void expect_equal(const std::vector<em::ObjectDef>& got, const Row (&want)[N], std::uint8_t node,
                  const char* what) {
  ASSERT_EQ(got.size(), N) << what << " node " << int(node);
  for (std::size_t i = 0; i < N; ++i) {
    const Row& r = want[i];
    const em::ObjectDef& d = got[i];
    std::ostringstream at;
    at << what << " node " << int(node) << " 0x" << std::hex << r.index << ":" << int(r.sub);
    EXPECT_EQ(d.index, r.index) << at.str();
    EXPECT_EQ(d.sub, r.sub) << at.str();
    EXPECT_EQ(d.type, r.type) << at.str();
    EXPECT_EQ(d.access, r.access) << at.str();
    EXPECT_EQ(d.mappable, r.mappable) << at.str();
    EXPECT_EQ(d.min, r.min) << at.str();
    EXPECT_EQ(d.max, r.max) << at.str();
    EXPECT_EQ(d.default_value, r.base + (r.per_node ? node : 0)) << at.str();
  }
}
std::vector<em::ObjectDef> defs(const em::Node& n) {
  std::vector<em::ObjectDef> v;
  for (const em::Object& o : n.dictionary()) v.push_back(o.def);
  return v;
}

TEST(EdsDictionary, DriveEdsEqualsTheCompiledInTable) {
  const eds::File f = eds::load(kDriveEds);
  for (const std::uint8_t node : std::initializer_list<std::uint8_t>{1, 4, 7, 127}) {
    expect_equal(em::dictionary_from_eds(f, node), kDrive, node, "EDS");
    em::HoldPlant plant;
    can::InprocBus bus;
    em::DriveConfig c{};
    c.node = node;
    em::EmulatedDrive d(*bus.attach(), plant, c);
    expect_equal(defs(d), kDrive, node, "EmulatedDrive");
  }
}

TEST(EdsDictionary, SensorEdsEqualsTheCompiledInTable) {
  const eds::File f = eds::load(kSensorEds);
  for (const std::uint8_t node : std::initializer_list<std::uint8_t>{8, 9, 100}) {
    expect_equal(em::dictionary_from_eds(f, node), kSensor, node, "EDS");
    em::ConstantForce force;
    can::InprocBus bus;
    em::SensorConfig c{};
    c.node = node;
    em::EmulatedForceSensor s(*bus.attach(), force, c);
    expect_equal(defs(s), kSensor, node, "EmulatedForceSensor");
  }
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}
int line_of(const std::string& text, std::size_t pos) {
  return 1 + static_cast<int>(
                 std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(pos), '\n'));
}
// `from` -> `to` in the section [section] of `text` (the first occurrence after its header);
// returns the position of `to`.
std::size_t replace_in(std::string& text, const std::string& section, const std::string& from,
                       const std::string& to) {
  const std::size_t h = text.find("[" + section + "]\n");
  EXPECT_NE(h, std::string::npos) << section;
  const std::size_t at = text.find(from, h);
  EXPECT_NE(at, std::string::npos) << section << " " << from;
  text.replace(at, from.size(), to);
  return at;
}

// A broken EDS: eds::Error naming the file, the section and the line.
struct Broken {
  const char* what;
  const char* section;  // where the text is changed
  const char* from;
  const char* to;
  const char* error_section;  // the section the error names
  const char* error_line;     // the line the error names: of this text (nullptr: of `to`)
  const char* message;        // a part of the message
};
const Broken kBroken[] = {
    {"missing object section", "6007", "[6007]", "[6008]", "OptionalObjects", "=0x6007\n",
     "has no section [6007]"},
    {"unknown DataType", "6040", "DataType=0x0006", "DataType=0x0099", "6040", nullptr,
     "unknown data type"},
    {"DataType not a number", "6040", "DataType=0x0006", "DataType=UNSIGNED16", "6040", nullptr,
     "not a number"},
    {"DefaultValue not a number", "6007", "DefaultValue=2", "DefaultValue=2x", "6007", nullptr,
     "not a number"},
    {"DefaultValue outside INTEGER16", "6007", "DefaultValue=2", "DefaultValue=40000", "6007",
     nullptr, "outside INTEGER16"},
    {"octal digit 8", "6007", "DefaultValue=2", "DefaultValue=08", "6007", nullptr, "not a number"},
    {"$NODEID in DataType", "1400sub1", "DataType=0x0007", "DataType=$NODEID", "1400sub1", nullptr,
     "$NODEID is allowed only in"},
    {"$NODEID in PDOMapping", "6040", "PDOMapping=1", "PDOMapping=$NODEID", "6040", nullptr,
     "$NODEID is allowed only in"},
    {"$NODEID times 2", "1400sub1", "DefaultValue=$NODEID+0x200", "DefaultValue=2*$NODEID",
     "1400sub1", nullptr, "expected $NODEID+<number>"},
    {"$NODEID subtracted", "1400sub1", "DefaultValue=$NODEID+0x200", "DefaultValue=0x200-$NODEID",
     "1400sub1", nullptr, "expected $NODEID+<number>"},
    {"$NODEID twice", "1400sub1", "DefaultValue=$NODEID+0x200", "DefaultValue=$NODEID+$NODEID",
     "1400sub1", nullptr, "$NODEID twice"},
    {"$NODEID overflows UNSIGNED8", "1400sub2", "DefaultValue=1", "DefaultValue=$NODEID+200",
     "1400sub2", nullptr, "for a node-ID 1..127"},
    {"duplicate section", "6502", "[6502]", "[6040]", "6040", nullptr, "duplicate section"},
    {"SubNumber too large", "1018", "SubNumber=5", "SubNumber=6", "1018", nullptr,
     "SubNumber=6 but 5"},
    {"unknown AccessType", "6040", "AccessType=rw", "AccessType=rx", "6040", nullptr,
     "expected ro, wo, rw"},
    {"unknown ObjectType", "6040", "ObjectType=0x7", "ObjectType=0x5", "6040", nullptr,
     "expected 0x7 (VAR), 0x8 (ARRAY) or 0x9 (RECORD)"},
    {"SupportedObjects wrong", "ManufacturerObjects", "SupportedObjects=3", "SupportedObjects=4",
     "ManufacturerObjects", nullptr, "SupportedObjects=4 but 3"},
    {"line without =", "6040", "PDOMapping=1", "PDOMapping 1", "6040", nullptr,
     "expected key=value"},
};

TEST(EdsReader, BrokenEdsNamesFileSectionAndLine) {
  const std::string good = read_text(kDriveEds);
  ASSERT_FALSE(good.empty());
  (void)eds::parse(good, "copy.eds");  // the unchanged copy reads
  for (const Broken& b : kBroken) {
    std::string text = good;
    const std::size_t at = replace_in(text, b.section, b.from, b.to);
    const int want_line =
        b.error_line == nullptr ? line_of(text, at) : line_of(text, text.find(b.error_line));
    try {
      (void)eds::parse(text, "copy.eds");
      ADD_FAILURE() << b.what << ": no error";
    } catch (const eds::Error& e) {
      EXPECT_EQ(e.file(), "copy.eds") << b.what;
      EXPECT_EQ(e.section(), b.error_section) << b.what << ": " << e.what();
      EXPECT_EQ(e.line(), want_line) << b.what << ": " << e.what();
      const std::string w = e.what();
      EXPECT_NE(w.find("copy.eds:" + std::to_string(want_line) + ": [" + b.error_section + "]"),
                std::string::npos)
          << b.what << ": " << w;
      EXPECT_NE(w.find(b.message), std::string::npos) << b.what << ": " << w;
    }
  }
}

// Entries the reader takes but the emulated node cannot hold: eds::Error from
// dictionary_from_eds with the entry's section and the line of its header.
TEST(EdsReader, EntriesTheNodeCannotHold) {
  const std::string good = read_text(kDriveEds);
  struct Case {
    const char* section;
    const char* from;
    const char* to;
    const char* message;
  };
  for (const Case& c :
       {Case{"6007", "DefaultValue=2", "DefaultValue=4", "outside LowLimit..HighLimit"},
        Case{"6007", "DataType=0x0003", "DataType=0x0009", "VISIBLE_STRING"},
        Case{"6007", "LowLimit=0", "LowLimit=5", "LowLimit above HighLimit"}}) {
    std::string text = good;
    (void)replace_in(text, c.section, c.from, c.to);
    const eds::File f = eds::parse(text, "copy.eds");
    try {
      (void)em::dictionary_from_eds(f, 1);
      ADD_FAILURE() << c.to << ": no error";
    } catch (const eds::Error& e) {
      EXPECT_EQ(e.section(), c.section) << e.what();
      EXPECT_EQ(e.line(), line_of(text, text.find(std::string("[") + c.section + "]\n")))
          << e.what();
      EXPECT_NE(std::string(e.what()).find(c.message), std::string::npos) << e.what();
    }
  }
}

// Numbers as CiA 306 §4.6.3 writes them.
TEST(EdsReader, NumberForms) {
  std::string text = read_text(kDriveEds);
  struct Case {
    const char* to;
    std::int64_t at_node_5;
  };
  for (const Case& c :
       {Case{"DefaultValue=0x1F", 0x1F}, Case{"DefaultValue=017", 15}, Case{"DefaultValue=0", 0},
        Case{"DefaultValue=$NODEID", 5}, Case{"DefaultValue=$NODEID+0x10", 0x15},
        Case{"DefaultValue=0x10+$NODEID", 0x15}, Case{"DefaultValue= $nodeid + 3", 8},
        Case{"DefaultValue=-5", -5}}) {
    std::string t = text;
    (void)replace_in(t, "6007", "DefaultValue=2", c.to);
    (void)replace_in(t, "6007", "LowLimit=0", "LowLimit=-10");
    (void)replace_in(t, "6007", "HighLimit=3", "HighLimit=0x100");
    const eds::File f = eds::parse(t, "copy.eds");
    const eds::Entry* e = f.find(0x6007, 0);
    ASSERT_NE(e, nullptr);
    ASSERT_TRUE(e->default_value.has_value()) << c.to;
    EXPECT_EQ(e->default_value->at(5), c.at_node_5) << c.to;
  }
}

// SDO upload (CiA 301 §7.2.4.3.6) of (index, sub) from node `node` on `bus`.
std::uint32_t upload(can::InprocBus& bus, can::Port& master, em::Node& n, std::uint16_t index,
                     std::uint8_t sub) {
  can::Frame req{};
  EXPECT_EQ(lwrctl::hal::cia301::encode_upload_request(n.node_id(), index, sub, req),
            lwrctl::hal::Status::kOk);
  EXPECT_EQ(master.send(req), lwrctl::hal::Status::kOk);
  (void)bus.deliver(1'000'000);
  n.step(1'000'000);
  (void)bus.deliver(2'000'000);
  std::array<can::Frame, 8> rx{};
  const std::size_t got = master.poll(rx);
  for (std::size_t i = 0; i < got; ++i) {
    if (rx[i].id == 0x580u + n.node_id() && rx[i].data[0] != 0x80) {
      return static_cast<std::uint32_t>(rx[i].data[4]) |
             (static_cast<std::uint32_t>(rx[i].data[5]) << 8) |
             (static_cast<std::uint32_t>(rx[i].data[6]) << 16) |
             (static_cast<std::uint32_t>(rx[i].data[7]) << 24);
    }
  }
  ADD_FAILURE() << "no upload response for 0x" << std::hex << index;
  return 0xDEADBEEF;
}

// [DeviceInfo] (what lwrctl-board checks the nodes against) and the EDS's own 0x1018:01-03
// and 0x1000 product part give the same identity, so the emulated node answers the
// identity check with what the EDS says.
TEST(EdsDictionary, DeviceInfoEqualsTheIdentityObject) {
  for (const std::string& path : {kDriveEds, kSensorEds}) {
    const eds::File f = eds::load(path);
    const auto dflt = [&](std::uint16_t index, std::uint8_t sub) -> std::int64_t {
      const eds::Entry* e = f.find(index, sub);
      EXPECT_NE(e, nullptr) << path;
      return e != nullptr && e->default_value ? e->default_value->at(1) : -1;
    };
    EXPECT_EQ(dflt(0x1018, 1), f.device.vendor_number) << path;
    EXPECT_EQ(dflt(0x1018, 2), f.device.product_number) << path;
    EXPECT_EQ(dflt(0x1018, 3), f.device.revision_number) << path;
    EXPECT_EQ(dflt(0x1000, 0) & 0xFFFF, f.device.product_number)
        << path;  // CiA 301 §7.5.2.1: the profile
  }
}

// A DefaultValue changed in a copy of the EDS is what the emulated node's SDO upload
// returns after power-on (and the committed file's value without the change).
TEST(EdsDictionary, DefaultValueOfAnEdsCopyIsWhatTheNodeUploads) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("lwrctl_eds_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::string drive = read_text(kDriveEds);
  (void)replace_in(drive, "6007", "DefaultValue=2", "DefaultValue=3");  // abort connection option
  (void)replace_in(drive, "1018sub3", "DefaultValue=0x10000", "DefaultValue=0x20003");  // revision
  (void)replace_in(drive, "1014", "DefaultValue=$NODEID+0x80",
                   "DefaultValue=$NODEID+0x90");  // COB-ID EMCY
  std::string sensor = read_text(kSensorEds);
  (void)replace_in(sensor, "1017", "DefaultValue=0", "DefaultValue=250");  // heartbeat producer
  std::ofstream(dir / "drive.eds") << drive;
  std::ofstream(dir / "sensor.eds") << sensor;

  struct Case {
    bool copy;
    std::uint16_t index;
    std::uint8_t sub;
    std::uint32_t want;
  };
  for (const bool copy : {false, true}) {
    em::HoldPlant plant;
    em::ConstantForce force;
    can::InprocBus bus;
    can::Port& master = *bus.attach();
    em::DriveConfig dc{};
    dc.node = 3;
    if (copy) dc.eds = (dir / "drive.eds").string();
    em::SensorConfig sc{};
    if (copy) sc.eds = (dir / "sensor.eds").string();
    em::EmulatedDrive d(*bus.attach(), plant, dc);
    em::EmulatedForceSensor s(*bus.attach(), force, sc);
    d.power_on(0);
    s.power_on(0);
    (void)bus.deliver(0);
    std::array<can::Frame, 8> rx{};
    (void)master.poll(rx);  // boot-up messages
    EXPECT_EQ(upload(bus, master, d, 0x6007, 0), copy ? 3u : 2u);
    EXPECT_EQ(upload(bus, master, d, 0x1018, 3), copy ? 0x20003u : 0x10000u);
    EXPECT_EQ(upload(bus, master, d, 0x1014, 0), copy ? 0x93u : 0x83u);
    EXPECT_EQ(upload(bus, master, s, 0x1017, 0), copy ? 250u : 0u);
    EXPECT_EQ(upload(bus, master, d, 0x6076, 0),
              176'000u);  // the drive's own value (DriveConfig) over the EDS
  }
  std::filesystem::remove_all(dir);
}

// An EDS without an object the drive's behaviour uses: refused at construction, naming
// the EDS file and the object.
TEST(EdsDictionary, DriveRefusesAnEdsWithoutAnObjectItNeeds) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("lwrctl_eds_need_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::string drive = read_text(kDriveEds);
  // 0x6040 out of the list and its section renamed to an unlisted manufacturer object.
  (void)replace_in(drive, "OptionalObjects", "SupportedObjects=28", "SupportedObjects=27");
  (void)replace_in(drive, "OptionalObjects", "15=0x6040\n", "");
  for (int i = 16; i <= 28; ++i) {
    (void)replace_in(drive, "OptionalObjects", std::to_string(i) + "=0x",
                     std::to_string(i - 1) + "=0x");
  }
  const std::size_t h = drive.find("[6040]\n");
  const std::size_t next = drive.find("\n[", h + 1);
  drive.erase(h, next + 1 - h);
  const std::string path = (dir / "no6040.eds").string();
  std::ofstream(path) << drive;
  em::HoldPlant plant;
  can::InprocBus bus;
  em::DriveConfig dc{};
  dc.eds = path;
  try {
    em::EmulatedDrive d(*bus.attach(), plant, dc);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find(path), std::string::npos) << w;
    EXPECT_NE(w.find("0x6040:0 (UNSIGNED16) missing"), std::string::npos) << w;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
