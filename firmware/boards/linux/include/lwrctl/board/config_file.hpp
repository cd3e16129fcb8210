#pragma once
// Configuration files of the board program (issue 20 item 2), JSON (nlohmann-json; no YAML
// library is installed, and the cross build would need one for aarch64 too): the bus
// file, in the manner of ros2_canopen's bus.yml (interfaces, bit rates, classic or FD,
// SYNC period; per node: node-ID, encoder counts, gear ratio, rated torque; the facade's
// heartbeat and SDO timeouts, the torque object), and the helpers the controller file
// (src/controller_file.hpp) reads with. A bad file throws ConfigError naming the file and
// the key (exit 3); the program reads its files before it opens a bus, so nothing is sent.
#include <Eigen/Core>
#include <cmath>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <istream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "lwrctl/board/arm_bus.hpp"
#include "lwrctl/board/loop.hpp"
#include "lwrctl/hal/joint_drives.hpp"

namespace lwrctl::board {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// "<file>: key '<key>': <what>".
[[noreturn]] void config_fail(const std::string& file, const std::string& key,
                              const std::string& what);

// JSON with every object's keys unique: nlohmann's parser keeps the last of two equal
// keys, which would silently drop the first value. on_duplicate(path) is called with the
// key's path ("a.b[2].c") and must throw.
nlohmann::json parse_unique_keys(std::istream& in,
                                 const std::function<void(const std::string&)>& on_duplicate);

// A JSON object from a file; ConfigError when unreadable (or a directory), not JSON, not
// an object, or with a key given twice in one object.
nlohmann::json load_json_object(const std::filesystem::path& file);

// Readers of one value at `key` (for the messages).
struct JsonAt {
  const std::string& file;
  // Only these keys in `obj` (a typo is an error, not a silent default).
  void only_keys(const nlohmann::json& obj, const std::string& prefix,
                 std::initializer_list<const char*> keys) const;
  const nlohmann::json& object(const nlohmann::json& v, const std::string& key) const;
  double number(const nlohmann::json& v, const std::string& key) const;  // finite
  double number_in(const nlohmann::json& v, const std::string& key, double lo, double hi,
                   const char* unit) const;
  long integer_in(const nlohmann::json& v, const std::string& key, long lo, long hi) const;
  bool boolean(const nlohmann::json& v, const std::string& key) const;
  std::string text(const nlohmann::json& v, const std::string& key) const;
  std::string one_of(const nlohmann::json& v, const std::string& key,
                     std::initializer_list<const char*> names) const;
  // N numbers; with scalar_ok, one number stands for all N.
  template <int N>
  Eigen::Matrix<double, N, 1> vec(const nlohmann::json& v, const std::string& key,
                                  bool scalar_ok) const {
    Eigen::Matrix<double, N, 1> out;
    if (scalar_ok && v.is_number()) return Eigen::Matrix<double, N, 1>::Constant(number(v, key));
    if (!v.is_array() || v.size() != static_cast<std::size_t>(N))
      config_fail(file, key,
                  "expected an array of " + std::to_string(N) + " numbers" +
                      (scalar_ok ? " or one number" : ""));
    for (int i = 0; i < N; ++i)
      out[i] = number(v[static_cast<std::size_t>(i)], key + "[" + std::to_string(i) + "]");
    return out;
  }
};

// The identity a CiA 306 EDS file gives a device: [1000] DefaultValue (device type),
// [DeviceInfo] VendorNumber, ProductNumber, RevisionNumber (CiA 306-1 §4.5.2, §4.6).
// Numbers as the EDS writes them: 0x hex, leading-0 octal or decimal ($NODEID
// expressions are refused). ConfigError "<bus file>: key '<key>': <eds>: ..." otherwise.
struct EdsIdentity {
  std::uint32_t device_type = 0, vendor = 0, product = 0, revision = 0;
};
EdsIdentity load_eds_identity(const std::filesystem::path& eds, const std::string& file,
                              const std::string& key);

// One bus's bit rates as the bus file says them (bitrates.hpp checks or sets them):
// bit/s, sample points in tenths of a percent (struct can_bittiming's unit; 0 = not
// given: the kernel's choice). data_* only on an FD bus.
struct BusBitrate {
  std::uint32_t bitrate = 0, sample_point = 0;
  std::uint32_t data_bitrate = 0, data_sample_point = 0;
};

// The bus file: what the facade is configured with, and the interfaces.
struct BusFile {
  std::vector<std::string> ifaces;
  std::vector<long> bitrate, data_bitrate;  // as the file says (0: no data_bitrate)
  std::vector<BusBitrate> rates;            // the same with the sample points, per bus
  bool fd = true;                           // the file's `fd`
  hal::JointDrivesConfig facade{};          // cycle_ns = the SYNC period
  ArmDrives arm{};  // per drive: encoder counts, gear ratio, rated torque (the emulated nodes')
  nlohmann::json as_read;              // for ctrl_summary.json
  std::vector<NodeIdentity> identity;  // the nodes with an `eds` key
};
// Reads and range-checks a bus file (docs/boards.md "Bus file"); ConfigError on a bad one.
BusFile load_bus_file(const std::filesystem::path& file);

}  // namespace lwrctl::board
