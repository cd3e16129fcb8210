#include "lwrctl/board/config_file.hpp"

#include <fstream>
#include <numbers>
#include <set>
#include <sstream>

namespace lwrctl::board {

using nlohmann::json;

void config_fail(const std::string& file, const std::string& key, const std::string& what) {
  throw ConfigError(file + ": key '" + key + "': " + what);
}

json load_json_object(const std::filesystem::path& file) {
  std::ifstream f(file);
  if (!f) throw ConfigError(file.string() + ": cannot be read");
  json j;
  try {
    j = json::parse(f);
  } catch (const json::parse_error& e) {
    throw ConfigError(file.string() + ": not JSON: " + e.what());
  }
  if (!j.is_object()) throw ConfigError(file.string() + ": expected a JSON object at the top");
  return j;
}

void JsonAt::only_keys(const json& obj, const std::string& prefix,
                       std::initializer_list<const char*> keys) const {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = false;
    for (const char* k : keys) known = known || it.key() == k;
    if (!known) {
      std::string list;
      for (const char* k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      config_fail(file, prefix + it.key(), "unknown key (expected one of: " + list + ")");
    }
  }
}

const json& JsonAt::object(const json& v, const std::string& key) const {
  if (!v.is_object()) config_fail(file, key, "expected an object");
  return v;
}

double JsonAt::number(const json& v, const std::string& key) const {
  if (!v.is_number()) config_fail(file, key, "expected a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) config_fail(file, key, "expected a finite number");
  return x;
}

double JsonAt::number_in(const json& v, const std::string& key, double lo, double hi,
                         const char* unit) const {
  const double x = number(v, key);
  if (x < lo || x > hi) {
    std::ostringstream m;
    m << x << " " << unit << " is outside the accepted range [" << lo << ", " << hi << "] " << unit;
    config_fail(file, key, m.str());
  }
  return x;
}

long JsonAt::integer_in(const json& v, const std::string& key, long lo, long hi) const {
  if (!v.is_number_integer()) config_fail(file, key, "expected a whole number");
  const long x = v.get<long>();
  if (x < lo || x > hi)
    config_fail(file, key,
                std::to_string(x) + " is outside the accepted range [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "]");
  return x;
}

bool JsonAt::boolean(const json& v, const std::string& key) const {
  if (!v.is_boolean()) config_fail(file, key, "expected true or false");
  return v.get<bool>();
}

std::string JsonAt::text(const json& v, const std::string& key) const {
  if (!v.is_string()) config_fail(file, key, "expected a string");
  return v.get<std::string>();
}

std::string JsonAt::one_of(const json& v, const std::string& key,
                           std::initializer_list<const char*> names) const {
  const std::string s = text(v, key);
  std::string list;
  for (const char* n : names) {
    if (s == n) return s;
    list += (list.empty() ? "" : ", ") + std::string(n);
  }
  config_fail(file, key, "expected one of " + list + ", got '" + s.substr(0, 40) + "'");
}

BusFile load_bus_file(const std::filesystem::path& path) {
  const std::string file = path.string();
  const json j = load_json_object(path);
  const JsonAt at{file};
  at.only_keys(j, "",
               {"buses", "fd", "sync_period_ms", "heartbeat_producer_ms", "heartbeat_timeout_ms",
                "sdo_timeout_ms", "torque_object", "joints", "force_sensor"});
  BusFile b;
  b.as_read = j;
  hal::JointDrivesConfig& c = b.facade;
  // Buses: interface names (as ip link knows them), bit rates.
  if (!j.contains("buses") || !j["buses"].is_array() || j["buses"].empty() ||
      j["buses"].size() > hal::kMaxBuses)
    config_fail(file, "buses", "expected an array of one or two buses");
  std::set<std::string> names;
  for (std::size_t i = 0; i < j["buses"].size(); ++i) {
    const std::string k = "buses[" + std::to_string(i) + "]";
    const json& bus = at.object(j["buses"][i], k);
    at.only_keys(bus, k + ".", {"interface", "bitrate", "data_bitrate"});
    if (!bus.contains("interface")) config_fail(file, k + ".interface", "missing");
    const std::string name = at.text(bus["interface"], k + ".interface");
    if (name.empty() || name.size() >= 16 || !names.insert(name).second)
      config_fail(file, k + ".interface", "expected a distinct interface name of 1-15 characters");
    b.ifaces.push_back(name);
    b.bitrate.push_back(bus.contains("bitrate")
                            ? at.integer_in(bus["bitrate"], k + ".bitrate", 10'000, 1'000'000)
                            : 1'000'000);
    b.data_bitrate.push_back(
        bus.contains("data_bitrate")
            ? at.integer_in(bus["data_bitrate"], k + ".data_bitrate", 10'000, 12'000'000)
            : 0);
  }
  const bool fd = j.contains("fd") ? at.boolean(j["fd"], "fd") : true;
  c.pdo_format = fd ? hal::cia301::PdoFormat::kFdBrs : hal::cia301::PdoFormat::kClassic;
  for (std::size_t i = 0; i < b.ifaces.size(); ++i) {
    const std::string k = "buses[" + std::to_string(i) + "].data_bitrate";
    if (fd && b.data_bitrate[i] == 0)
      config_fail(file, k, "a CAN FD bus (fd: true) needs its data bit rate");
    if (fd && b.data_bitrate[i] < b.bitrate[i]) config_fail(file, k, "below the nominal bit rate");
    if (!fd && b.data_bitrate[i] != 0) config_fail(file, k, "a classic bus (fd: false) has none");
  }
  auto ms_to_ns = [](double ms) { return static_cast<std::uint64_t>(std::llround(ms * 1e6)); };
  if (j.contains("sync_period_ms"))
    c.cycle_ns = ms_to_ns(at.number_in(j["sync_period_ms"], "sync_period_ms", 0.1, 1000, "ms"));
  if (j.contains("heartbeat_producer_ms"))
    c.heartbeat_producer_ms = static_cast<std::uint16_t>(
        at.integer_in(j["heartbeat_producer_ms"], "heartbeat_producer_ms", 1, 1000));
  if (j.contains("heartbeat_timeout_ms"))
    c.heartbeat_timeout_ns =
        ms_to_ns(at.number_in(j["heartbeat_timeout_ms"], "heartbeat_timeout_ms",
                              2.0 * c.heartbeat_producer_ms, 1e7, "ms"));
  if (j.contains("sdo_timeout_ms"))
    c.sdo_timeout_ns = ms_to_ns(at.number_in(j["sdo_timeout_ms"], "sdo_timeout_ms", 1, 1e7, "ms"));
  c.torque_object = !j.contains("torque_object") || at.one_of(j["torque_object"], "torque_object",
                                                              {"fine", "per-mille"}) == "fine"
                        ? hal::TorqueObject::kTargetTorqueFine
                        : hal::TorqueObject::kTargetTorquePerMille;
  // Nodes: the 7 drives in joint order, then the force sensor.
  const long buses = static_cast<long>(b.ifaces.size());
  std::set<long> ids;
  auto node_id = [&](const json& n, const std::string& k) {
    if (!n.contains("node_id")) config_fail(file, k + ".node_id", "missing");
    const long id = at.integer_in(n["node_id"], k + ".node_id", 1, 127);
    if (!ids.insert(id).second)
      config_fail(file, k + ".node_id", "node-ID " + std::to_string(id) + " twice");
    return static_cast<std::uint8_t>(id);
  };
  auto bus_of = [&](const json& n, const std::string& k) {
    if (!n.contains("bus")) config_fail(file, k + ".bus", "missing");
    return static_cast<std::uint8_t>(at.integer_in(n["bus"], k + ".bus", 0, buses - 1));
  };
  if (!j.contains("joints") || !j["joints"].is_array() || j["joints"].size() != hal::kJointCount)
    config_fail(file, "joints", "expected an array of 7 drives, joint 1 first");
  for (std::size_t i = 0; i < hal::kJointCount; ++i) {
    const std::string k = "joints[" + std::to_string(i) + "]";
    const json& n = at.object(j["joints"][i], k);
    at.only_keys(n, k + ".",
                 {"node_id", "bus", "encoder_counts_per_rev", "gear_ratio", "rated_torque_nm"});
    c.node[i] = node_id(n, k);
    c.bus[i] = bus_of(n, k);
    for (const char* req : {"encoder_counts_per_rev", "gear_ratio", "rated_torque_nm"})
      if (!n.contains(req)) config_fail(file, k + "." + req, "missing");
    const long enc =
        at.integer_in(n["encoder_counts_per_rev"], k + ".encoder_counts_per_rev", 1, 1L << 31);
    const double gear = at.number_in(n["gear_ratio"], k + ".gear_ratio", 1, 10'000, "");
    const double rated =
        at.number_in(n["rated_torque_nm"], k + ".rated_torque_nm", 0.001, 4e6, "N m");
    const double per_rad = static_cast<double>(enc) * gear / (2.0 * std::numbers::pi);
    c.increments_per_rad[i] = per_rad;
    c.velocity_units_per_rad_s[i] = per_rad;  // 0x606C in increments/s
    c.rated_torque_mnm[i] = static_cast<std::uint32_t>(std::llround(rated * 1000.0));
  }
  if (!j.contains("force_sensor")) config_fail(file, "force_sensor", "missing");
  const json& s = at.object(j["force_sensor"], "force_sensor");
  at.only_keys(s, "force_sensor.", {"node_id", "bus"});
  c.sensor.node = node_id(s, "force_sensor");
  c.sensor.bus = bus_of(s, "force_sensor");
  for (long bus = 0; bus < buses; ++bus) {
    bool used = c.sensor.bus == bus;
    for (std::uint8_t x : c.bus) used = used || x == bus;
    if (!used) config_fail(file, "buses[" + std::to_string(bus) + "]", "no node is on this bus");
  }
  return b;
}

}  // namespace lwrctl::board
