// lwrctl.can: a candump log read line by line with the hal's parser (parse_candump) and
// every frame decoded with the hal's own decoders: NMT, SYNC, heartbeat, EMCY (code name,
// class), SDO through the hal's SdoClient (abort names from sdo_abort_name), PDOs by the
// mapping the log's SDO writes configure (else the JointDrives default), CiA 402 states of
// the statuswords and commands of the controlwords.
#include <algorithm>
#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "common.hpp"
#include "lwrctl/hal/can/candump.hpp"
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

namespace lwrctl::python {
namespace {

namespace can = hal::can;
namespace c301 = hal::cia301;
namespace c402 = hal::cia402;
namespace obj = hal::cia402::object;

const char* nmt_command_name(c301::NmtCommand c) {
  switch (c) {
    case c301::NmtCommand::kStart:
      return "start";
    case c301::NmtCommand::kStop:
      return "stop";
    case c301::NmtCommand::kEnterPreOperational:
      return "enter pre-operational";
    case c301::NmtCommand::kResetNode:
      return "reset node";
    case c301::NmtCommand::kResetCommunication:
      return "reset communication";
  }
  return "unknown";
}

struct Mapping {
  c301::PdoMapping map{};
  bool known = false;
};

// The PDO mappings of JointDrives::init (hal::drive_pdo_mappings, sensor_pdo_mappings) for drives
// on nodes `drives` and the force sensor on `sensor`, keyed by COB-ID.
std::map<std::uint32_t, c301::PdoMapping> joint_drives_mapping(const std::vector<int>& drives,
                                                               int sensor, bool fine) {
  const hal::DrivePdoMappings d = hal::drive_pdo_mappings(
      fine ? hal::TorqueObject::kTargetTorqueFine : hal::TorqueObject::kTargetTorquePerMille);
  const c301::PdoMapping &rpdo1 = d.rpdo1, &tpdo1 = d.tpdo1, &tpdo2 = d.tpdo2;
  const hal::SensorPdoMappings sm = hal::sensor_pdo_mappings();
  const c301::PdoMapping &s1 = sm.tpdo1, &s2 = sm.tpdo2;
  std::map<std::uint32_t, c301::PdoMapping> m;
  for (int n : drives) {
    const auto node = static_cast<std::uint32_t>(n);
    m[c301::cob::kRpdo1Base + node] = rpdo1;
    m[c301::cob::kTpdo1Base + node] = tpdo1;
    m[c301::cob::kTpdo1Base + c301::cob::kPdoStep + node] = tpdo2;
  }
  if (sensor > 0) {
    const auto node = static_cast<std::uint32_t>(sensor);
    m[c301::cob::kTpdo1Base + node] = s1;
    m[c301::cob::kTpdo1Base + c301::cob::kPdoStep + node] = s2;
  }
  return m;
}

// Signed objects of the mapping (the rest are unsigned).
bool is_signed(std::uint16_t index) {
  return index == obj::kPositionActual || index == obj::kVelocityActual ||
         index == obj::kTargetTorque || index == obj::kTorqueActual ||
         index == obj::kTargetTorqueFine || index == obj::kTorqueActualFine || index == 0x2100;
}

std::string hex_index(std::uint16_t index, std::uint8_t sub) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X.%u", index, sub);
  return buf;
}

std::uint32_t le32(const can::Frame& f, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(f.data[at + i]) << (8 * i);
  return v;
}

// SDO frame (request 0x600 + node or response 0x580 + node): command, index, sub, data;
// aborts named by the hal's table.
void decode_sdo(const can::Frame& f, bool request, py::dict& r) {
  r["kind"] = request ? "SDO request" : "SDO response";
  if (f.len < c301::sdo::kFrameLength) {
    r["error"] = hal::to_string(hal::Status::kTooShort);
    return;
  }
  const std::uint8_t cmd = f.data[0];
  const auto index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
  r["index"] = index;
  r["sub"] = f.data[3];
  r["object"] = hex_index(index, f.data[3]);
  if (cmd == c301::sdo::kAbort) {
    const std::uint32_t code = le32(f, 4);
    r["command"] = "abort";
    r["abort_code"] = code;
    r["abort_name"] = c301::sdo_abort_name(code);
    return;
  }
  const int cs = (cmd & c301::sdo::kCsMask) >> c301::sdo::kCsShift;
  const bool expedited =
      (cmd & c301::sdo::kExpedited) != 0 && (cmd & c301::sdo::kSizeIndicated) != 0;
  const int size = expedited ? 4 - ((cmd & c301::sdo::kSizeNMask) >> c301::sdo::kSizeNShift) : 0;
  if (request) {
    if (cs == c301::sdo::kCcsInitiateDownload) {
      r["command"] = "download";
      r["size"] = size;
      r["value"] = le32(f, 4) & (size >= 4 ? 0xFFFFFFFFu : ((1u << (8 * size)) - 1u));
    } else if (cs == c301::sdo::kCcsInitiateUpload) {
      r["command"] = "upload";
    } else {
      r["command"] = "unsupported";
    }
  } else {
    if (cs == c301::sdo::kScsInitiateDownload) {
      r["command"] = "download response";
    } else if (cs == c301::sdo::kScsInitiateUpload) {
      r["command"] = "upload response";
      r["size"] = size;
      r["value"] = le32(f, 4) & (size >= 4 || size == 0 ? 0xFFFFFFFFu : ((1u << (8 * size)) - 1u));
    } else {
      r["command"] = "unsupported";
    }
  }
}

// What the log's SDO traffic configures: per node, the PDO mappings (0x1600 + k / 0x1A00 + k)
// and COB-IDs (0x1400 + k / 0x1800 + k sub 1) of the downloads the server confirmed.
struct LoggedPdo {
  c301::PdoMapping map{};
  bool mapped = false;       // sub 0 was written
  std::uint32_t cob_id = 0;  // 0: the default 0x180/0x200 + k * 0x100 + node
};
struct NodeSdo {
  c301::SdoClient client{};  // the hal's client, started with each logged request
  bool download = false;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t value = 0;
  std::map<std::pair<int, int>, LoggedPdo> pdos;  // (0 = RPDO / 1 = TPDO, number 0..)
};

void apply_download(NodeSdo& n) {
  const std::uint16_t idx = n.index;
  auto in_range = [idx](std::uint16_t base) { return idx >= base && idx < base + 0x200; };
  if (in_range(c301::pdo::kRpdoMapBase) || in_range(c301::pdo::kTpdoMapBase)) {
    const bool tx = in_range(c301::pdo::kTpdoMapBase);
    LoggedPdo& p =
        n.pdos[{tx ? 1 : 0, idx - (tx ? c301::pdo::kTpdoMapBase : c301::pdo::kRpdoMapBase)}];
    if (n.sub == 0) {
      p.map.count =
          static_cast<std::uint8_t>(std::min<std::uint32_t>(n.value, c301::kMaxPdoEntries));
      p.mapped = true;
    } else if (n.sub <= c301::kMaxPdoEntries) {
      p.map.entries[n.sub - 1u] = c301::mapping_entry(n.value);
    }
  } else if ((in_range(c301::pdo::kRpdoCommBase) || in_range(c301::pdo::kTpdoCommBase)) &&
             n.sub == c301::pdo::kSubCobId) {
    const bool tx = in_range(c301::pdo::kTpdoCommBase);
    n.pdos[{tx ? 1 : 0, idx - (tx ? c301::pdo::kTpdoCommBase : c301::pdo::kRpdoCommBase)}].cob_id =
        n.value;
  }
}

// A logged SDO request started on the node's hal client (which also encodes it: the
// logged frame must be what the hal would send) or a client abort.
void sdo_request(const can::Frame& f, int node, NodeSdo& n, py::dict& r) {
  decode_sdo(f, true, r);
  if (!r.contains("command") || r.contains("error")) return;
  const std::string cmd = r["command"].cast<std::string>();
  n.client = c301::SdoClient{};
  if (cmd != "download" && cmd != "upload") return;
  n.download = cmd == "download";
  n.index = r["index"].cast<std::uint16_t>();
  n.sub = r["sub"].cast<std::uint8_t>();
  n.value = n.download ? r["value"].cast<std::uint32_t>() : 0;
  can::Frame request{};
  constexpr std::uint64_t kNoTimeout = std::uint64_t{1} << 62;
  const auto id = static_cast<std::uint8_t>(node);
  const hal::Status s =
      n.download ? n.client.start_download(id, n.index, n.sub, n.value,
                                           static_cast<std::uint8_t>(r["size"].cast<int>()),
                                           f.timestamp_ns, kNoTimeout, request)
                 : n.client.start_upload(id, n.index, n.sub, f.timestamp_ns, kNoTimeout, request);
  request.timestamp_ns = f.timestamp_ns;
  if (s != hal::Status::kOk || !can::same_content(request, f)) {
    r["error"] = "not a request the hal's SDO client sends";
    n.client = c301::SdoClient{};
  }
}

// A logged SDO response, decoded by the node's hal client if it has the request.
void sdo_response(const can::Frame& f, NodeSdo& n, py::dict& r) {
  decode_sdo(f, false, r);
  if (!n.client.busy()) return;  // the log started after the request: the frame's fields only
  can::Frame abort_out{};
  const c301::SdoRx rx = n.client.on_frame(f, abort_out);
  switch (rx) {
    case c301::SdoRx::kCompleted:
      if (n.download) {
        apply_download(n);
      } else {
        r["value"] = n.client.value();
        r["size"] = n.client.size();
      }
      break;
    case c301::SdoRx::kServerAborted:
      r["abort_code"] = n.client.abort_code();
      r["abort_name"] = c301::sdo_abort_name(n.client.abort_code());
      break;
    case c301::SdoRx::kProtocolError:
      r["error"] = std::string("protocol error: the client aborts with ") +
                   c301::sdo_abort_name(n.client.abort_code());
      break;
    case c301::SdoRx::kIgnored:
      break;
  }
}

// The mapping of a PDO frame: the one the log's SDO downloads configured for this COB-ID,
// else the JointDrives default.
const c301::PdoMapping* find_mapping(std::uint32_t id, std::map<int, NodeSdo>& nodes,
                                     const std::map<std::uint32_t, c301::PdoMapping>& defaults,
                                     bool& from_log) {
  const std::uint32_t fn = id & ~static_cast<std::uint32_t>(c301::kNodeIdMask);
  const bool tx = fn >= c301::cob::kTpdo1Base &&
                  fn < c301::cob::kTpdo1Base + 4 * c301::cob::kPdoStep &&
                  ((fn - c301::cob::kTpdo1Base) % c301::cob::kPdoStep) == 0;
  for (auto& [node, n] : nodes) {
    for (const auto& [key, p] : n.pdos) {
      if (!p.mapped) continue;
      const std::uint32_t base = key.first == 1 ? c301::cob::kTpdo1Base : c301::cob::kRpdo1Base;
      const std::uint32_t def = base +
                                static_cast<std::uint32_t>(key.second) * c301::cob::kPdoStep +
                                static_cast<std::uint32_t>(node);
      const std::uint32_t cob = p.cob_id != 0 ? (p.cob_id & can::kMaxStandardId) : def;
      if (cob == id && (key.first == 1) == tx && c301::validate(p.map) == hal::Status::kOk) {
        from_log = true;
        return &p.map;
      }
    }
  }
  from_log = false;
  const auto it = defaults.find(id);
  return it == defaults.end() ? nullptr : &it->second;
}

py::list read_candump(const std::string& path, const std::vector<int>& drives, int sensor,
                      const std::string& torque_object) {
  if (torque_object != "fine" && torque_object != "per-mille")
    throw py::value_error("torque_object: \"fine\" or \"per-mille\", got \"" + torque_object +
                          "\"");
  const auto mapping = joint_drives_mapping(drives, sensor, torque_object == "fine");
  // An ifstream opens a directory on Linux and then reads nothing: an empty log, not an
  // error, unless it is asked.
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw py::value_error(path + ": is a directory, not a candump log");
  std::ifstream in(path);
  if (!in) throw py::value_error(path + ": cannot open");
  std::map<int, std::uint16_t> last_cw;  // per node, for the fault-reset edge
  std::map<int, NodeSdo> nodes;
  py::list out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    can::Frame f{};
    std::string_view iface;
    const hal::Status ps = can::parse_candump(line, f, iface);
    if (ps != hal::Status::kOk)
      throw py::value_error(path + ":" + std::to_string(line_no) + ": " + hal::to_string(ps) +
                            ": " + line);
    py::dict r;
    r["time"] = static_cast<double>(f.timestamp_ns) * 1e-9;
    r["iface"] = std::string(iface);
    r["id"] = f.id;
    r["fd"] = f.fd();
    r["data"] = py::bytes(reinterpret_cast<const char*>(f.data.data()), f.payload().size());
    r["node"] = py::none();
    const std::uint32_t id = f.id;
    const auto node = static_cast<int>(id & c301::kNodeIdMask);
    const std::uint32_t fn = id & ~static_cast<std::uint32_t>(c301::kNodeIdMask);
    const c301::PdoFormat fmt = f.fd() ? c301::PdoFormat::kFdBrs : c301::PdoFormat::kClassic;
    if (f.extended()) {
      r["kind"] = "unknown";
    } else if (id == c301::cob::kNmt) {
      c301::NmtCommand cmd{};
      std::uint8_t target = 0;
      const hal::Status s = c301::decode_nmt(f, cmd, target);
      r["kind"] = "NMT";
      if (s == hal::Status::kOk) {
        r["command"] = nmt_command_name(cmd);
        r["node"] = target;
      } else {
        r["error"] = hal::to_string(s);
      }
    } else if (id == c301::cob::kSync) {
      std::uint8_t counter = 0;
      const hal::Status s = c301::decode_sync(f, counter, fmt);
      r["kind"] = "SYNC";
      r["counter"] = counter;
      if (s != hal::Status::kOk) r["error"] = hal::to_string(s);
    } else if (fn == c301::cob::kEmcyBase && node != 0) {
      c301::Emcy e{};
      const hal::Status s = c301::decode_emcy(f, e);
      r["kind"] = "EMCY";
      r["node"] = node;
      if (s == hal::Status::kOk) {
        r["code"] = e.code;
        r["code_name"] = c301::emcy_code_name(e.code);
        r["class"] = c301::to_string(c301::emcy_class(e.code));
        r["error_register"] = e.error_register;
      } else {
        r["error"] = hal::to_string(s);
      }
    } else if (fn == c301::cob::kHeartbeatBase) {
      std::uint8_t n = 0;
      c301::NmtState st{};
      const hal::Status s = c301::decode_heartbeat(f, n, st);
      r["kind"] = "heartbeat";
      r["node"] = node;
      if (s == hal::Status::kOk)
        r["state"] = c301::to_string(st);
      else
        r["error"] = hal::to_string(s);
    } else if (fn == c301::cob::kSdoRxBase || fn == c301::cob::kSdoTxBase) {
      r["node"] = node;
      if (fn == c301::cob::kSdoRxBase)
        sdo_request(f, node, nodes[node], r);
      else
        sdo_response(f, nodes[node], r);
    } else if (bool from_log = false;
               const c301::PdoMapping* pm = find_mapping(id, nodes, mapping, from_log)) {
      const c301::PdoMapping& pdo_map = *pm;
      std::array<std::uint64_t, c301::kMaxPdoEntries> raw{};
      const hal::Status s = c301::decode_pdo(pdo_map, id, f, raw, fmt);
      r["mapping"] = from_log ? "log" : "default";
      const bool rx =
          fn >= c301::cob::kRpdo1Base && ((fn - c301::cob::kRpdo1Base) % c301::cob::kPdoStep) == 0;
      r["kind"] = rx ? "RPDO" : "TPDO";
      r["pdo"] =
          1 + (fn - (rx ? c301::cob::kRpdo1Base : c301::cob::kTpdo1Base)) / c301::cob::kPdoStep;
      r["node"] = node;
      if (s != hal::Status::kOk) {
        r["error"] = hal::to_string(s);
      } else {
        py::dict values;
        for (std::size_t i = 0; i < pdo_map.count; ++i) {
          const auto& e = pdo_map.entries[i];
          const std::string key = hex_index(e.index, e.sub);
          if (is_signed(e.index))
            values[key.c_str()] = c301::sign_extend(raw[i], e.bits);
          else
            values[key.c_str()] = raw[i];
          if (e.index == obj::kStatusword && e.sub == 0) {
            const auto sw = static_cast<std::uint16_t>(raw[i]);
            r["statusword"] = sw;
            r["cia402_state"] = c402::to_string(c402::decode_statusword(sw));
          }
          if (e.index == obj::kControlword && e.sub == 0) {
            const auto cw = static_cast<std::uint16_t>(raw[i]);
            const auto prev = last_cw.count(node) ? last_cw[node] : std::uint16_t{0};
            r["controlword"] = cw;
            r["cia402_command"] = c402::to_string(c402::decode_controlword(cw, prev));
            last_cw[node] = cw;
          }
          if (e.index == obj::kTargetTorqueFine || e.index == obj::kTorqueActualFine)
            values[(key + " N m").c_str()] =
                c402::fine_to_torque(static_cast<std::int32_t>(c301::sign_extend(raw[i], e.bits)));
        }
        r["values"] = values;
      }
    } else {
      r["kind"] = "unknown";
      r["node"] = node;
    }
    out.append(r);
  }
  if (in.bad()) throw py::value_error(path + ": read error after line " + std::to_string(line_no));
  return out;
}

}  // namespace

void bind_can(py::module_& m) {
  m.def(
      "read_candump", &read_candump, py::arg("path"),
      py::arg("drives") = std::vector<int>{1, 2, 3, 4, 5, 6, 7}, py::arg("sensor") = 8,
      py::arg("torque_object") = "fine",
      "Reads a candump -L log (hal parse_candump) into one dict per frame, decoded by the hal: "
      "kind (NMT, SYNC, heartbeat, EMCY, SDO request/response, RPDO, TPDO, unknown), node, and per "
      "kind command / counter / state / code, code_name, class / index, sub, value, abort_code, "
      "abort_name (SDO through the hal's SdoClient) / values by object, statusword and "
      "cia402_state, controlword and cia402_command. PDOs by the mapping the log's SDO writes "
      "configure, else the JointDrives default for the drives' nodes, the sensor node and the "
      "torque object (\"fine\" 0x2071 or \"per-mille\" 0x6071).");
  py::list states;
  for (std::size_t i = 0; i < c402::kDriveStateCount; ++i)
    states.append(c402::to_string(static_cast<c402::DriveState>(i)));
  m.attr("CIA402_STATES") = states;
}

}  // namespace lwrctl::python
