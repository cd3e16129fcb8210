#pragma once
// CiA 306 (v1.3) electronic data sheet reader for host code (the emulated nodes; usable
// by the board's configuration code): the INI sections [FileInfo], [DeviceInfo],
// [MandatoryObjects] / [OptionalObjects] / [ManufacturerObjects] (SupportedObjects=N,
// 1=0x1000 ...), one [XXXX] section per listed object and [XXXXsubY] per sub-index of
// an ARRAY or RECORD (§4.6). Numbers: decimal, 0x hex, leading-0 octal; DefaultValue,
// LowLimit and HighLimit may be "$NODEID", "$NODEID+N" or "N+$NODEID" (§4.6.3), which the
// node-ID resolves. Every error is an eds::Error naming file, section and line.
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace lwrctl::emulated::eds {

class Error : public std::runtime_error {
 public:
  Error(const std::string& file, const std::string& section, int line, const std::string& what);
  [[nodiscard]] const std::string& file() const noexcept { return file_; }
  [[nodiscard]] const std::string& section() const noexcept { return section_; }
  [[nodiscard]] int line() const noexcept { return line_; }

 private:
  std::string file_, section_;
  int line_;
};

// CiA 301 Table 44 object types and the basic data types of Table 44 / CiA 306 §4.6.3.
enum class ObjectType : std::uint8_t { kVar = 0x7, kArray = 0x8, kRecord = 0x9 };
inline constexpr std::uint16_t kBoolean = 0x0001, kInteger8 = 0x0002, kInteger16 = 0x0003,
                               kInteger32 = 0x0004, kUnsigned8 = 0x0005, kUnsigned16 = 0x0006,
                               kUnsigned32 = 0x0007, kReal32 = 0x0008, kVisibleString = 0x0009,
                               kOctetString = 0x000A, kUnicodeString = 0x000B, kReal64 = 0x0011,
                               kInteger64 = 0x0015, kUnsigned64 = 0x001B;
// "UNSIGNED16" ..., nullptr for a data type this reader does not know.
[[nodiscard]] const char* data_type_name(std::uint16_t t) noexcept;
[[nodiscard]] bool is_integer(std::uint16_t t) noexcept;  // BOOLEAN, INTEGERn, UNSIGNEDn

// A number as written: base + (node_id ? the node-ID : 0).
struct Value {
  std::int64_t base{0};
  bool node_id{false};
  [[nodiscard]] std::int64_t at(std::uint8_t node) const noexcept {
    return base + (node_id ? node : 0);
  }
};

// One value of the dictionary: a VAR [XXXX] (sub 0) or a sub-index [XXXXsubY].
struct Entry {
  std::uint16_t index{0};
  std::uint8_t sub{0};
  std::string name;
  std::uint16_t data_type{0};
  std::string access;  // ro, wo, rw, rwr, rww, const (lower case)
  std::optional<Value> default_value, low_limit, high_limit;  // integer data types
  std::string default_text;                                   // as written (strings, REAL32)
  bool pdo_mapping{false};
  std::string section;  // e.g. "6040", "1018sub2"
  int line{0};          // of the section header
};

struct Object {
  std::uint16_t index{0};
  std::string name;
  ObjectType type{ObjectType::kVar};
  std::vector<Entry> entries;  // VAR: one (sub 0); ARRAY / RECORD: by sub-index
  std::string section;
  int line{0};
};

struct DeviceInfo {
  std::string vendor_name, product_name;
  std::uint32_t vendor_number{0}, product_number{0}, revision_number{0};
};

struct File {
  std::string path;
  std::map<std::string, std::string> file_info;  // [FileInfo] key -> value
  DeviceInfo device;
  std::vector<Object> objects;  // by index
  [[nodiscard]] const Object* find(std::uint16_t index) const noexcept;
  [[nodiscard]] const Entry* find(std::uint16_t index, std::uint8_t sub) const noexcept;
};

// `name` is the file name the errors give.
[[nodiscard]] File parse(std::string_view text, const std::string& name);
[[nodiscard]] File load(const std::string& path);

}  // namespace lwrctl::emulated::eds
