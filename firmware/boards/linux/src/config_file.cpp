#include "lwrctl/board/config_file.hpp"

#include <cctype>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

namespace lwrctl::board {

using nlohmann::json;

void config_fail(const std::string& file, const std::string& key, const std::string& what) {
  throw ConfigError(file + ": key '" + key + "': " + what);
}

json parse_unique_keys(std::istream& in,
                       const std::function<void(const std::string&)>& on_duplicate) {
  struct Frame {
    bool array = false;
    std::size_t index = 0;  // array: index of the current element
    std::set<std::string> keys;
    std::string key;  // object: the current key
  };
  std::vector<Frame> st;
  auto element_done = [&] {
    if (!st.empty() && st.back().array) ++st.back().index;
  };
  auto path = [&](const std::string& last) {
    // (Appended piece by piece: GCC 12's -Wrestrict misfires on the concatenations.)
    std::string p;
    for (std::size_t i = 0; i + 1 < st.size() || (i < st.size() && st[i].array); ++i) {
      if (st[i].array) {
        p.append("[").append(std::to_string(st[i].index)).append("]");
      } else {
        if (!p.empty()) p.append(".");
        p.append(st[i].key);
      }
    }
    if (!p.empty()) p.append(".");
    return p.append(last);
  };
  json::parser_callback_t cb = [&](int, json::parse_event_t ev, json& parsed) {
    switch (ev) {
      case json::parse_event_t::object_start:
        st.push_back(Frame{});
        break;
      case json::parse_event_t::array_start:
        st.push_back(Frame{true, 0, {}, {}});
        break;
      case json::parse_event_t::key: {
        const std::string k = parsed.get<std::string>();
        if (!st.back().keys.insert(k).second) on_duplicate(path(k));
        st.back().key = k;
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        st.pop_back();
        element_done();
        break;
      case json::parse_event_t::value:
        element_done();
        break;
    }
    return true;
  };
  return json::parse(in, cb);
}

json load_json_object(const std::filesystem::path& file) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec))
    throw ConfigError(file.string() + ": is a directory, expected a JSON file");
  std::ifstream f(file);
  if (!f) throw ConfigError(file.string() + ": cannot be read");
  json j;
  try {
    j = parse_unique_keys(f, [&](const std::string& key) {
      config_fail(file.string(), key, "given twice (a JSON key must be unique)");
    });
  } catch (const json::parse_error& e) {
    throw ConfigError(file.string() + ": not JSON: " + e.what());
  } catch (const std::ios_base::failure& e) {
    throw ConfigError(file.string() + ": cannot be read: " + e.what());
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
  if (v.is_number_unsigned() &&
      v.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<long>::max()))
    config_fail(file, key,
                std::to_string(v.get<std::uint64_t>()) + " is outside the accepted range [" +
                    std::to_string(lo) + ", " + std::to_string(hi) + "]");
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

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

}  // namespace

EdsIdentity load_eds_identity(const std::filesystem::path& eds, const std::string& file,
                              const std::string& key) {
  std::ifstream f(eds);
  if (!f) config_fail(file, key, eds.string() + ": cannot be read");
  // INI: [section] lines, key=value lines, ';' comments; names case-insensitive.
  std::map<std::string, std::string> kv;  // "section.key" -> value
  std::string section, line;
  while (std::getline(f, line)) {
    line = trim(line);
    if (line.empty() || line[0] == ';') continue;
    if (line.front() == '[' && line.back() == ']') {
      section = lower(trim(line.substr(1, line.size() - 2)));
      continue;
    }
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    kv[section + "." + lower(trim(line.substr(0, eq)))] = trim(line.substr(eq + 1));
  }
  auto number = [&](const char* sec, const char* name) -> std::uint32_t {
    const auto it = kv.find(lower(sec) + "." + lower(name));
    const std::string where = eds.string() + ": [" + sec + "] " + name;
    if (it == kv.end()) config_fail(file, key, where + " missing");
    const std::string& v = it->second;
    std::size_t used = 0;
    unsigned long long x = 0;
    try {
      x = std::stoull(v, &used, 0);  // base 0: 0x hex, leading 0 octal, else decimal
    } catch (const std::exception&) {
      used = 0;
    }
    if (v.empty() || used != v.size() || x > 0xFFFFFFFFull)
      config_fail(file, key, where + " = '" + v.substr(0, 40) + "': expected an UNSIGNED32 number");
    return static_cast<std::uint32_t>(x);
  };
  EdsIdentity id;
  id.device_type = number("1000", "DefaultValue");
  id.vendor = number("DeviceInfo", "VendorNumber");
  id.product = number("DeviceInfo", "ProductNumber");
  id.revision = number("DeviceInfo", "RevisionNumber");
  return id;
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
    at.only_keys(bus, k + ".",
                 {"interface", "bitrate", "data_bitrate", "sample_point", "data_sample_point"});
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
    // Sample points as a fraction of the bit (0.875 = 87.5 %); the kernel takes tenths of
    // a percent. Not given: the kernel's default (CiA 301's 87.5 % below 800 kbit/s).
    auto sample_point = [&](const char* key) -> std::uint32_t {
      if (!bus.contains(key)) return 0;
      return static_cast<std::uint32_t>(
          std::lround(1000.0 * at.number_in(bus[key], k + "." + key, 0.5, 0.95, "")));
    };
    BusBitrate r;
    r.bitrate = static_cast<std::uint32_t>(b.bitrate.back());
    r.data_bitrate = static_cast<std::uint32_t>(b.data_bitrate.back());
    r.sample_point = sample_point("sample_point");
    r.data_sample_point = sample_point("data_sample_point");
    b.rates.push_back(r);
  }
  const bool fd = j.contains("fd") ? at.boolean(j["fd"], "fd") : true;
  b.fd = fd;
  c.pdo_format = fd ? hal::cia301::PdoFormat::kFdBrs : hal::cia301::PdoFormat::kClassic;
  for (std::size_t i = 0; i < b.ifaces.size(); ++i) {
    const std::string k = "buses[" + std::to_string(i) + "].data_bitrate";
    if (fd && b.data_bitrate[i] == 0)
      config_fail(file, k, "a CAN FD bus (fd: true) needs its data bit rate");
    if (fd && b.data_bitrate[i] < b.bitrate[i]) config_fail(file, k, "below the nominal bit rate");
    if (!fd && b.data_bitrate[i] != 0) config_fail(file, k, "a classic bus (fd: false) has none");
    if (!fd && b.rates[i].data_sample_point != 0)
      config_fail(file, "buses[" + std::to_string(i) + "].data_sample_point",
                  "a classic bus (fd: false) has none");
  }
  auto ms_to_ns = [](double ms) { return static_cast<std::uint64_t>(std::llround(ms * 1e6)); };
  if (j.contains("sync_period_ms"))
    c.cycle_ns = ms_to_ns(at.number_in(j["sync_period_ms"], "sync_period_ms", 0.1, 1000, "ms"));
  if (j.contains("heartbeat_producer_ms"))
    c.heartbeat_producer_ms = static_cast<std::uint16_t>(
        at.integer_in(j["heartbeat_producer_ms"], "heartbeat_producer_ms", 1, 1000));
  if (j.contains("heartbeat_timeout_ms")) {
    c.heartbeat_timeout_ns =
        ms_to_ns(at.number_in(j["heartbeat_timeout_ms"], "heartbeat_timeout_ms",
                              2.0 * c.heartbeat_producer_ms, 1e7, "ms"));
  } else if (static_cast<double>(c.heartbeat_timeout_ns) < 2e6 * c.heartbeat_producer_ms) {
    // The default consumer timeout must cover two producer periods too (CiA 301: a
    // consumer time shorter than the producer's period reports a lost node every period).
    config_fail(file, "heartbeat_timeout_ms",
                "missing: the default " + std::to_string(c.heartbeat_timeout_ns / 1'000'000) +
                    " ms is below 2 x " + "heartbeat_producer_ms = " +
                    std::to_string(2 * c.heartbeat_producer_ms) + " ms; give heartbeat_timeout_ms");
  }
  if (j.contains("sdo_timeout_ms"))
    c.sdo_timeout_ns = ms_to_ns(at.number_in(j["sdo_timeout_ms"], "sdo_timeout_ms", 1, 1e7, "ms"));
  auto torque_object = [&](const json& v, const std::string& k) {
    return at.one_of(v, k, {"fine", "per-mille"}) == "fine"
               ? hal::TorqueObject::kTargetTorqueFine
               : hal::TorqueObject::kTargetTorquePerMille;
  };
  c.torque_object = j.contains("torque_object") ? torque_object(j["torque_object"], "torque_object")
                                                : hal::TorqueObject::kTargetTorqueFine;
  // Per node, the file-level values unless the node says otherwise (the same ranges).
  auto node_settings = [&](const json& n, const std::string& k, std::size_t slot) {
    hal::NodeSettings& s = c.per_node[slot];
    if (n.contains("heartbeat_timeout_ms"))
      s.heartbeat_timeout_ns =
          ms_to_ns(at.number_in(n["heartbeat_timeout_ms"], k + ".heartbeat_timeout_ms",
                                2.0 * c.heartbeat_producer_ms, 1e7, "ms"));
    if (n.contains("sdo_timeout_ms"))
      s.sdo_timeout_ns =
          ms_to_ns(at.number_in(n["sdo_timeout_ms"], k + ".sdo_timeout_ms", 1, 1e7, "ms"));
    if (slot < hal::kJointCount && n.contains("torque_object")) {
      s.torque_object_set = true;
      s.torque_object = torque_object(n["torque_object"], k + ".torque_object");
    }
  };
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
                 {"node_id", "bus", "encoder_counts_per_rev", "gear_ratio", "rated_torque_nm",
                  "eds", "heartbeat_timeout_ms", "sdo_timeout_ms", "torque_object"});
    node_settings(n, k, i);
    c.node[i] = node_id(n, k);
    c.bus[i] = bus_of(n, k);
    for (const char* req : {"encoder_counts_per_rev", "gear_ratio", "rated_torque_nm"})
      if (!n.contains(req)) config_fail(file, k + "." + req, "missing");
    const long enc =
        at.integer_in(n["encoder_counts_per_rev"], k + ".encoder_counts_per_rev", 1, 1L << 31);
    // 0x6091: motor revolutions (sub 1) per shaft revolution (sub 2 = 1), UNSIGNED32.
    const long gear = at.integer_in(n["gear_ratio"], k + ".gear_ratio", 1, 10'000);
    const double rated =
        at.number_in(n["rated_torque_nm"], k + ".rated_torque_nm", 0.001, 4e6, "N m");
    b.arm.encoder_increments[i] = static_cast<std::uint32_t>(enc);
    b.arm.gear_ratio[i] = static_cast<std::uint32_t>(gear);
    b.arm.rated_torque[static_cast<Eigen::Index>(i)] = rated;
    const double per_rad = increments_per_rad(b.arm, i);
    c.increments_per_rad[i] = per_rad;
    c.velocity_units_per_rad_s[i] = per_rad;  // 0x606C in increments/s
    c.rated_torque_mnm[i] = rated_torque_mnm(b.arm, i);
  }
  if (!j.contains("force_sensor")) config_fail(file, "force_sensor", "missing");
  const json& s = at.object(j["force_sensor"], "force_sensor");
  at.only_keys(s, "force_sensor.",
               {"node_id", "bus", "eds", "heartbeat_timeout_ms", "sdo_timeout_ms"});
  node_settings(s, "force_sensor", hal::kSensorSlot);
  c.sensor.node = node_id(s, "force_sensor");
  c.sensor.bus = bus_of(s, "force_sensor");
  // EDS files (relative to the bus file's folder): the identity checked at start-up.
  auto eds = [&](const json& n, const std::string& k, std::uint8_t node, std::uint8_t bus,
                 const std::string& who, std::size_t slot) {
    if (!n.contains("eds")) return;
    std::filesystem::path e = at.text(n["eds"], k + ".eds");
    if (e.is_relative()) e = path.parent_path() / e;
    const EdsIdentity x = load_eds_identity(e, file, k + ".eds");
    NodeIdentity id;
    id.node = node;
    id.bus = bus;
    id.who = who;
    id.source = e.string();
    id.device_type = x.device_type;
    id.vendor = x.vendor;
    id.product = x.product;
    id.revision = x.revision;
    id.slot = slot;
    b.identity.push_back(id);
  };
  for (std::size_t i = 0; i < hal::kJointCount; ++i)
    eds(j["joints"][i], "joints[" + std::to_string(i) + "]", c.node[i], c.bus[i],
        "joint " + std::to_string(i + 1), i);
  eds(s, "force_sensor", c.sensor.node, c.sensor.bus, "force sensor", hal::kSensorSlot);

  for (long bus = 0; bus < buses; ++bus) {
    bool used = c.sensor.bus == bus;
    for (std::uint8_t x : c.bus) used = used || x == bus;
    if (!used) config_fail(file, "buses[" + std::to_string(bus) + "]", "no node is on this bus");
  }
  return b;
}

}  // namespace lwrctl::board
