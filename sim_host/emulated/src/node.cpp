#include "lwrctl/emulated/node.hpp"

#include <algorithm>
#include <cstdio>
#include <stdexcept>

#include "lwrctl/hal/cia301/cob_id.hpp"
#include "lwrctl/hal/cia301/emcy.hpp"
#include "lwrctl/hal/cia301/pdo.hpp"
#include "lwrctl/hal/cia301/sdo.hpp"
#include "lwrctl/hal/cia301/sdo_abort.hpp"
#include "lwrctl/hal/cia301/sync.hpp"

namespace lwrctl::emulated {

namespace {
using cia301::NmtState;
using cia301::SdoAbort;
using hal::Status;
constexpr std::uint32_t code(SdoAbort a) noexcept { return static_cast<std::uint32_t>(a); }
constexpr std::int64_t kU32Max = 0xFFFFFFFFll;

std::int64_t from_raw(std::uint32_t raw, DataType t) noexcept {
  switch (t) {
    case DataType::kU8:
      return raw & 0xFFu;
    case DataType::kI8:
      return static_cast<std::int8_t>(raw & 0xFFu);
    case DataType::kU16:
      return raw & 0xFFFFu;
    case DataType::kI16:
      return static_cast<std::int16_t>(raw & 0xFFFFu);
    case DataType::kU32:
      return raw;
    case DataType::kI32:
      return static_cast<std::int32_t>(raw);
  }
  return 0;
}

std::uint16_t get_u16(const can::Frame& f, std::size_t at) noexcept {
  return static_cast<std::uint16_t>(f.data[at] | (f.data[at + 1] << 8));
}
std::uint32_t get_u32(const can::Frame& f, std::size_t at) noexcept {
  return static_cast<std::uint32_t>(f.data[at]) |
         (static_cast<std::uint32_t>(f.data[at + 1]) << 8) |
         (static_cast<std::uint32_t>(f.data[at + 2]) << 16) |
         (static_cast<std::uint32_t>(f.data[at + 3]) << 24);
}
void put_u32(can::Frame& f, std::size_t at, std::uint32_t v) noexcept {
  for (std::size_t i = 0; i < 4; ++i)
    f.data[at + i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}
bool plain(const can::Frame& f) noexcept { return !f.extended() && !f.rtr() && !f.fd(); }
bool is_comm(std::uint16_t index) noexcept { return index >= 0x1000 && index <= 0x1FFF; }
bool is_pdo_param(std::uint16_t index) noexcept { return index >= 0x1400 && index <= 0x1BFF; }
}  // namespace

std::size_t byte_size(DataType t) noexcept {
  switch (t) {
    case DataType::kU8:
    case DataType::kI8:
      return 1;
    case DataType::kU16:
    case DataType::kI16:
      return 2;
    case DataType::kU32:
    case DataType::kI32:
      return 4;
  }
  return 0;
}

const char* to_string(DataType t) noexcept {
  switch (t) {
    case DataType::kU8:
      return "UNSIGNED8";
    case DataType::kI8:
      return "INTEGER8";
    case DataType::kU16:
      return "UNSIGNED16";
    case DataType::kI16:
      return "INTEGER16";
    case DataType::kU32:
      return "UNSIGNED32";
    case DataType::kI32:
      return "INTEGER32";
  }
  return "?";
}

std::vector<ObjectDef> dictionary_from_eds(const eds::File& f, std::uint8_t node_id) {
  std::vector<ObjectDef> out;
  for (const eds::Object& o : f.objects) {
    for (const eds::Entry& e : o.entries) {
      ObjectDef d{};
      d.index = e.index;
      d.sub = e.sub;
      d.name = e.name;
      std::int64_t lo = 0, hi = 0;
      switch (e.data_type) {
        case eds::kUnsigned8:
          d.type = DataType::kU8, lo = 0, hi = 255;
          break;
        case eds::kInteger8:
          d.type = DataType::kI8, lo = -128, hi = 127;
          break;
        case eds::kUnsigned16:
          d.type = DataType::kU16, lo = 0, hi = 65535;
          break;
        case eds::kInteger16:
          d.type = DataType::kI16, lo = -32768, hi = 32767;
          break;
        case eds::kUnsigned32:
          d.type = DataType::kU32, lo = 0, hi = kU32Max;
          break;
        case eds::kInteger32:
          d.type = DataType::kI32, lo = -2147483648ll, hi = 2147483647ll;
          break;
        default:
          throw eds::Error(f.path, e.section, e.line,
                           std::string("DataType ") + eds::data_type_name(e.data_type) +
                               ": the emulated node holds UNSIGNED8/16/32 and INTEGER8/16/32 only");
      }
      if (e.access == "const") {
        d.access = Access::kConst;
      } else if (e.access == "ro") {
        d.access = Access::kRo;
      } else if (e.access == "wo") {
        d.access = Access::kWo;
      } else {
        d.access = Access::kRw;  // rw, rwr, rww
      }
      d.mappable = e.pdo_mapping;
      d.min = e.low_limit ? e.low_limit->at(node_id) : lo;
      d.max = e.high_limit ? e.high_limit->at(node_id) : hi;
      if (!e.default_value) throw eds::Error(f.path, e.section, e.line, "no DefaultValue");
      d.default_value = e.default_value->at(node_id);
      if (d.min > d.max) throw eds::Error(f.path, e.section, e.line, "LowLimit above HighLimit");
      if (d.default_value < d.min || d.default_value > d.max) {
        throw eds::Error(
            f.path, e.section, e.line,
            "DefaultValue " + std::to_string(d.default_value) + " outside LowLimit..HighLimit");
      }
      out.push_back(d);
    }
  }
  return out;
}

const char* to_string(Access a) noexcept {
  switch (a) {
    case Access::kConst:
      return "const";
    case Access::kRo:
      return "ro";
    case Access::kWo:
      return "wo";
    case Access::kRw:
      return "rw";
  }
  return "?";
}

eds::File load_node_eds(const std::string& path, const char* committed) {
  return eds::load(path.empty() ? std::string(LWRCTL_EDS_DIR) + "/" + committed : path);
}

Node::Node(can::Port& port, std::uint8_t node_id, const eds::File& eds)
    : port_(&port), node_(node_id), eds_path_(eds.path) {
  for (ObjectDef& d : dictionary_from_eds(eds, node_id)) od_.push_back(Object{std::move(d), 0});
  for (Object& o : od_) o.value = o.def.default_value;
  // The objects every node's behaviour reads (NMT, SYNC, heartbeat, EMCY, SDO).
  require(od::kDeviceType, 0, DataType::kU32);
  require(od::kErrorRegister, 0, DataType::kU8);
  require(od::kCobIdSync, 0, DataType::kU32);
  require(od::kProducerHeartbeat, 0, DataType::kU16);
  // The PDOs the EDS has (od_ is sorted: find() works already), RPDOs first, as sent.
  for (const bool rpdo : {true, false}) {
    const std::uint16_t comm = rpdo ? 0x1400 : 0x1800;
    for (std::uint16_t k = 0; k < 0x200; ++k) {
      if (find(static_cast<std::uint16_t>(comm + k), 1) != nullptr ||
          find(static_cast<std::uint16_t>(comm + 0x200 + k), 0) != nullptr) {
        add_pdo(rpdo, static_cast<std::uint16_t>(k + 1));
      }
    }
  }
  finish_dictionary();
}

void Node::require(std::uint16_t index, std::uint8_t sub, DataType type) const {
  const Object* o = find(index, sub);
  if (o == nullptr || o->def.type != type) {
    char what[64];
    std::snprintf(what, sizeof what, "object 0x%04X:%u (%s) ", index, sub, to_string(type));
    throw std::invalid_argument(eds_path_ + ": " + what +
                                (o == nullptr ? "missing" : "has another data type") +
                                ": the emulated node's behaviour needs it");
  }
}

void Node::set_default(std::uint16_t index, std::uint8_t sub, std::int64_t v) {
  Object* o = find_mut(index, sub);
  if (o == nullptr || v < o->def.min || v > o->def.max) {
    char what[80];
    std::snprintf(what, sizeof what, "object 0x%04X:%u: the device's value %lld ", index, sub,
                  static_cast<long long>(v));
    throw std::invalid_argument(eds_path_ + ": " + what +
                                (o == nullptr ? "has no object" : "is outside its limits"));
  }
  o->def.default_value = v;
  o->value = v;
}

void Node::add_pdo(bool rpdo, std::uint16_t number) {
  const auto comm = static_cast<std::uint16_t>((rpdo ? 0x1400 : 0x1800) + number - 1);
  const auto map = static_cast<std::uint16_t>(comm + 0x200);
  require(comm, 1, DataType::kU32);
  require(comm, 2, DataType::kU8);
  require(map, 0, DataType::kU8);
  for (std::uint8_t s = 1; s <= 8; ++s) require(map, s, DataType::kU32);
  Pdo p{};
  p.rpdo = rpdo;
  p.number = number;
  pdos_.push_back(p);
}

void Node::finish_dictionary() {
  // dictionary_from_eds gives the order already; find() relies on it.
  std::stable_sort(od_.begin(), od_.end(), [](const Object& a, const Object& b) {
    return a.def.index != b.def.index ? a.def.index < b.def.index : a.def.sub < b.def.sub;
  });
  auto at = [this](std::uint16_t index, std::uint8_t sub) {
    return static_cast<std::size_t>(find(index, sub) - od_.data());
  };
  for (Pdo& p : pdos_) {
    const auto comm = static_cast<std::uint16_t>((p.rpdo ? 0x1400 : 0x1800) + p.number - 1);
    const auto map = static_cast<std::uint16_t>(comm + 0x200);
    p.cob = at(comm, 1);
    p.type = at(comm, 2);
    p.count = at(map, 0);
    for (std::uint8_t s = 1; s <= 8; ++s) p.entry[s - 1u] = at(map, s);
  }
  finished_ = true;
  for (Pdo& p : pdos_) compile(p);
}

const Object* Node::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const auto it = std::lower_bound(
      od_.begin(), od_.end(), std::pair{index, sub},
      [](const Object& o, const std::pair<std::uint16_t, std::uint8_t>& k) {
        return o.def.index != k.first ? o.def.index < k.first : o.def.sub < k.second;
      });
  return it != od_.end() && it->def.index == index && it->def.sub == sub ? &*it : nullptr;
}
Object* Node::find_mut(std::uint16_t index, std::uint8_t sub) noexcept {
  return const_cast<Object*>(static_cast<const Node*>(this)->find(index, sub));
}
std::int64_t Node::value(std::uint16_t index, std::uint8_t sub) const noexcept {
  const Object* o = find(index, sub);
  return o != nullptr ? o->value : 0;
}
void Node::set_value(std::uint16_t index, std::uint8_t sub, std::int64_t v) noexcept {
  if (Object* o = find_mut(index, sub)) o->value = v;
}

void Node::send(const can::Frame& f) noexcept {
  if (powered_) (void)port_->send(f);  // a full queue loses the frame, as on a real controller
}

void Node::set_nmt(NmtState s) noexcept {
  const NmtState from = nmt_;
  nmt_ = s;
  if (s == NmtState::kOperational && from != s) {
    for (Pdo& p : pdos_) p.sent = false;  // type 0: the first SYNC in operational sends
  }
  if (from != s) on_nmt(from, s);
}

void Node::reset_communication(std::uint64_t now_ns) noexcept {
  for (Object& o : od_) {
    if (is_comm(o.def.index)) o.value = o.def.default_value;
  }
  for (Pdo& p : pdos_) {
    p.pending = false;
    compile(p);
  }
  sync_count_ = 0;
  // Initialising -> boot-up message -> pre-operational (CiA 301 §7.3.2.2, Figure 48).
  nmt_ = NmtState::kBootUp;
  can::Frame f{};
  if (cia301::encode_heartbeat(node_, NmtState::kBootUp, f) == Status::kOk) send(f);
  set_nmt(NmtState::kPreOperational);
  next_heartbeat_ns_ =
      now_ns + static_cast<std::uint64_t>(value(od::kProducerHeartbeat, 0)) * 1'000'000u;
}

void Node::power_on(std::uint64_t now_ns) noexcept {
  powered_ = true;
  for (Object& o : od_) o.value = o.def.default_value;
  on_reset_application();
  reset_communication(now_ns);
}

void Node::power_off() noexcept {
  powered_ = false;
  nmt_ = NmtState::kBootUp;
  on_power_off();
}

void Node::step(std::uint64_t now_ns) noexcept {
  if (!powered_) {
    (void)port_->poll(rx_);  // the frames are lost: the node is off
    return;
  }
  for (;;) {
    const std::size_t n = port_->poll(rx_);
    for (std::size_t i = 0; i < n; ++i) on_frame(rx_[i], now_ns);
    if (n < rx_.size()) break;
  }
  tick(now_ns);
}

void Node::tick(std::uint64_t now_ns) noexcept {
  if (!powered_) return;
  // Heartbeat producer (CiA 301 §7.2.8.3.2.2): on time, whatever the bus carries.
  const auto period = static_cast<std::uint64_t>(value(od::kProducerHeartbeat, 0)) * 1'000'000u;
  if (period != 0 && now_ns >= next_heartbeat_ns_) {
    can::Frame f{};
    if (cia301::encode_heartbeat(node_, nmt_, f) == Status::kOk) send(f);
    next_heartbeat_ns_ += period;
    if (next_heartbeat_ns_ <= now_ns) next_heartbeat_ns_ = now_ns + period;  // late tick: no burst
  }
  on_tick(now_ns);
}

void Node::on_frame(const can::Frame& f, std::uint64_t now_ns) noexcept {
  if (!powered_) return;
  // PDO frame format: a node on an FD bus takes SYNC and RPDOs as FD frames only (and
  // still every other service as classic frames); a classic node never takes FD frames.
  const bool fd_pdos = pdo_format_ == cia301::PdoFormat::kFdBrs;
  if (f.fd()) {
    const bool pdo_or_sync =
        f.id == static_cast<std::uint32_t>(value(od::kCobIdSync, 0) & 0x7FF) ||
        std::any_of(pdos_.begin(), pdos_.end(), [&](const Pdo& p) {
          return p.rpdo && f.id == (static_cast<std::uint32_t>(od_[p.cob].value) & 0x7FFu);
        });
    if (!fd_pdos || !pdo_or_sync || f.extended()) {
      if (pdo_or_sync || f.id == cia301::cob::kNmt || f.id == cia301::cob::kSdoRxBase + node_)
        ++format_errors_;
      return;
    }
  } else if (!plain(f)) {
    return;
  }
  if (f.id == cia301::cob::kNmt) {
    handle_nmt(f, now_ns);
    return;
  }
  if (nmt_ == NmtState::kStopped) return;  // stopped: only NMT and error control (Table 76)
  if (f.id == cia301::cob::kSdoRxBase + node_) {
    handle_sdo(f, now_ns);
    return;
  }
  if (f.id == static_cast<std::uint32_t>(value(od::kCobIdSync, 0) & 0x7FF)) {
    if (f.fd() != fd_pdos) {
      ++format_errors_;
      return;
    }
    handle_sync(f, now_ns);
    return;
  }
  if (nmt_ != NmtState::kOperational) return;  // PDOs only in operational
  for (Pdo& p : pdos_) {
    if (p.rpdo && pdo_valid(p) && f.id == (static_cast<std::uint32_t>(od_[p.cob].value) & 0x7FFu)) {
      if (f.fd() != fd_pdos) {
        ++format_errors_;
        return;
      }
      handle_rpdo(p, f);
      return;
    }
  }
}

void Node::handle_nmt(const can::Frame& f, std::uint64_t now_ns) noexcept {
  cia301::NmtCommand cmd{};
  std::uint8_t target = 0;
  if (cia301::decode_nmt(f, cmd, target) != Status::kOk) return;
  if (target != 0 && target != node_) return;
  switch (cmd) {
    case cia301::NmtCommand::kStart:
      set_nmt(NmtState::kOperational);
      break;
    case cia301::NmtCommand::kStop:
      set_nmt(NmtState::kStopped);
      break;
    case cia301::NmtCommand::kEnterPreOperational:
      set_nmt(NmtState::kPreOperational);
      break;
    case cia301::NmtCommand::kResetNode:
      for (Object& o : od_) {
        if (!is_comm(o.def.index)) o.value = o.def.default_value;
      }
      on_reset_application();
      reset_communication(now_ns);
      break;
    case cia301::NmtCommand::kResetCommunication:
      reset_communication(now_ns);
      break;
  }
}

void Node::abort(std::uint16_t index, std::uint8_t sub, std::uint32_t c) noexcept {
  can::Frame f{};
  if (cia301::encode_abort(node_, false, index, sub, c, f) == Status::kOk) {
    send(f);
    ++aborts_sent_;
  }
}

void Node::handle_sdo(const can::Frame& f, std::uint64_t now_ns) noexcept {
  if (f.len != cia301::sdo::kFrameLength) return;  // not an SDO request: no reply (§7.2.4.3)
  const std::uint8_t cs = f.data[0];
  const auto ccs = static_cast<std::uint8_t>((cs & cia301::sdo::kCsMask) >> cia301::sdo::kCsShift);
  const std::uint16_t index = get_u16(f, 1);
  const std::uint8_t sub = f.data[3];
  if (cs == cia301::sdo::kAbort) return;  // the client aborted: nothing is running here
  if (ccs != cia301::sdo::kCcsInitiateDownload && ccs != cia301::sdo::kCcsInitiateUpload) {
    abort(index, sub, code(SdoAbort::kCommandSpecifierInvalid));
    return;
  }
  Object* o = find_mut(index, sub);
  if (o == nullptr) {
    const bool index_exists =
        std::any_of(od_.begin(), od_.end(), [&](const Object& x) { return x.def.index == index; });
    abort(index, sub,
          code(index_exists ? SdoAbort::kSubIndexDoesNotExist : SdoAbort::kObjectDoesNotExist));
    return;
  }
  const std::size_t size = byte_size(o->def.type);
  can::Frame r{};
  r.id = cia301::cob::kSdoTxBase + node_;
  r.len = cia301::sdo::kFrameLength;
  r.data[1] = f.data[1];
  r.data[2] = f.data[2];
  r.data[3] = sub;
  if (ccs == cia301::sdo::kCcsInitiateUpload) {
    if (o->def.access == Access::kWo) {
      abort(index, sub, code(SdoAbort::kWriteOnly));
      return;
    }
    r.data[0] =
        static_cast<std::uint8_t>((cia301::sdo::kScsInitiateUpload << cia301::sdo::kCsShift) |
                                  ((4u - size) << cia301::sdo::kSizeNShift) |
                                  cia301::sdo::kExpedited | cia301::sdo::kSizeIndicated);
    put_u32(r, 4, static_cast<std::uint32_t>(o->value & 0xFFFFFFFFll));
    for (std::size_t i = size; i < 4; ++i) r.data[4 + i] = 0;
    send(r);
    return;
  }
  // Initiate download. Only expedited transfers (every object is <= 4 bytes).
  if ((cs & cia301::sdo::kExpedited) == 0) {
    abort(index, sub, code(SdoAbort::kUnsupportedAccess));
    return;
  }
  if (o->def.access == Access::kRo || o->def.access == Access::kConst) {
    abort(index, sub, code(SdoAbort::kReadOnly));
    return;
  }
  if ((cs & cia301::sdo::kSizeIndicated) != 0) {
    const std::size_t n = 4u - ((cs & cia301::sdo::kSizeNMask) >> cia301::sdo::kSizeNShift);
    if (n != size) {
      abort(index, sub, code(SdoAbort::kLengthMismatch));
      return;
    }
  }
  const std::uint32_t raw = get_u32(f, 4);
  if (size < 4 && (cs & cia301::sdo::kSizeIndicated) == 0 && (raw >> (8 * size)) != 0) {
    abort(index, sub,
          code(SdoAbort::kLengthMismatch));  // size not indicated, but more bytes than the type has
    return;
  }
  const std::int64_t v = from_raw(raw, o->def.type);
  std::uint32_t c = is_pdo_param(index) ? check_pdo_write(*o, v) : 0;
  if (c == 0 && index == od::kStoreParameters) {
    // The emulator has no non-volatile memory: a correct "save" cannot be executed.
    c = static_cast<std::uint32_t>(v) == od::kSaveSignature ? code(SdoAbort::kGeneralError)
                                                            : code(SdoAbort::kCannotTransfer);
  }
  if (c == 0 && v > o->def.max) c = code(SdoAbort::kValueTooHigh);
  if (c == 0 && v < o->def.min) c = code(SdoAbort::kValueTooLow);
  if (c == 0) c = check_device_write(*o, v);
  if (c != 0) {
    abort(index, sub, c);
    return;
  }
  o->value = v;
  if (index == od::kProducerHeartbeat)
    next_heartbeat_ns_ = now_ns + static_cast<std::uint64_t>(v) * 1'000'000u;
  if (Pdo* p = pdo_of(index)) compile(*p);
  on_written(*o);
  r.data[0] = static_cast<std::uint8_t>(cia301::sdo::kScsInitiateDownload << cia301::sdo::kCsShift);
  send(r);
}

Node::Pdo* Node::pdo_of(std::uint16_t index) noexcept {
  for (Pdo& p : pdos_) {
    const auto comm = static_cast<std::uint16_t>((p.rpdo ? 0x1400 : 0x1800) + p.number - 1);
    if (index == comm || index == comm + 0x200) return &p;
  }
  return nullptr;
}

bool Node::pdo_valid(const Pdo& p) const noexcept {
  return (static_cast<std::uint32_t>(od_[p.cob].value) & cia301::pdo::kCobIdInvalid) == 0;
}

// CiA 301 §7.5.2.35-38: PDO parameters change only in pre-operational (this device's
// choice, allowed by Table 76); while the PDO is valid the COB-ID's bits 0-29 and the
// mapping are frozen (the transmission type is not); mapping entries only while sub 0 is 0.
std::uint32_t Node::check_pdo_write(const Object& o, std::int64_t v) noexcept {
  Pdo* p = pdo_of(o.def.index);
  if (p == nullptr) return code(SdoAbort::kObjectDoesNotExist);
  if (nmt_ != NmtState::kPreOperational) return code(SdoAbort::kCannotTransferDeviceState);
  const bool valid = pdo_valid(*p);
  const bool comm = o.def.index < (p->rpdo ? 0x1600 : 0x1A00);
  const auto u = static_cast<std::uint32_t>(v);
  if (comm && o.def.sub == 1) {
    if ((u & cia301::pdo::kCobIdExtended) != 0)
      return code(SdoAbort::kInvalidValue);  // 29-bit: not supported
    const std::uint32_t old = static_cast<std::uint32_t>(od_[p->cob].value);
    const bool new_valid = (u & cia301::pdo::kCobIdInvalid) == 0;
    // §7.5.2.35: bits 0-29 must not change while the PDO exists.
    if (valid && new_valid && (u & 0x1FFFFFFFu) != (old & 0x1FFFFFFFu))
      return code(SdoAbort::kInvalidValue);
    if (new_valid && ((u & 0x7FFu) == 0 || (u & 0x1FFFF800u) != 0))
      return code(SdoAbort::kInvalidValue);
    return 0;
  }
  if (comm && o.def.sub == 2) {
    // §7.5.2.35 / .37: the transmission type may change while the PDO is valid (only the
    // COB-ID and the inhibit time, which these nodes do not have, are frozen then).
    if (u > cia301::pdo::kTransmissionSyncMax && u < 254)
      return code(SdoAbort::kInvalidValue);  // reserved, RTR
    if (!p->rpdo && u >= 254)
      return code(SdoAbort::kInvalidValue);  // no event source: TPDOs are SYNC-driven
    return 0;
  }
  // Mapping parameter.
  if (valid) return code(SdoAbort::kCannotTransferDeviceState);
  if (o.def.sub == 0) {
    if (v > 8) return 0;  // the range check answers "value too high"
    std::size_t bits = 0;
    std::array<cia301::PdoEntry, cia301::kMaxPdoEntries> entries{};
    const auto n = static_cast<std::size_t>(v);
    for (std::size_t i = 0; i < n; ++i) {
      const auto e = cia301::mapping_entry(static_cast<std::uint32_t>(od_[p->entry[i]].value));
      const Object* m = find(e.index, e.sub);
      if (m == nullptr) return code(SdoAbort::kObjectDoesNotExist);
      bits += e.bits;
      entries[i] = e;
    }
    if (bits > cia301::kMaxPdoBits) return code(SdoAbort::kPdoLengthExceeded);
    return check_mapping(p->rpdo, p->number, std::span<const cia301::PdoEntry>(entries.data(), n));
  }
  if (od_[p->count].value != 0)
    return code(SdoAbort::kCannotTransferDeviceState);  // mapping not disabled
  if (u == 0) return 0;
  const auto e = cia301::mapping_entry(u);
  const Object* m = find(e.index, e.sub);
  if (m == nullptr) return code(SdoAbort::kObjectDoesNotExist);
  const bool direction_ok = p->rpdo ? (m->def.access == Access::kRw || m->def.access == Access::kWo)
                                    : (m->def.access != Access::kWo);
  if (!m->def.mappable || !direction_ok || e.bits != 8 * byte_size(m->def.type)) {
    return code(SdoAbort::kCannotBeMapped);
  }
  return 0;
}

void Node::compile(Pdo& p) noexcept {
  if (!finished_) return;
  p.mapped_count = 0;
  std::size_t bits = 0;
  const auto n = static_cast<std::size_t>(od_[p.count].value);
  for (std::size_t i = 0; i < n && i < 8; ++i) {
    const auto e = cia301::mapping_entry(static_cast<std::uint32_t>(od_[p.entry[i]].value));
    const Object* m = find(e.index, e.sub);
    if (m == nullptr) continue;  // cannot happen: sub 0 is checked
    p.mapped[p.mapped_count] = static_cast<std::size_t>(m - od_.data());
    p.bits[p.mapped_count] = e.bits;
    ++p.mapped_count;
    bits += e.bits;
  }
  p.bytes = (bits + 7) / 8;
  p.sent = false;  // new parameters: a type-0 TPDO sends at the next SYNC
}

void Node::write_mapped(Pdo& p, std::span<const std::uint64_t> raw) noexcept {
  for (std::size_t i = 0; i < p.mapped_count; ++i) {
    Object& o = od_[p.mapped[i]];
    const std::int64_t v = from_raw(static_cast<std::uint32_t>(raw[i] & 0xFFFFFFFFu), o.def.type);
    o.value = std::clamp(v, o.def.min, o.def.max);  // a PDO cannot be refused: saturate
    on_written(o);
  }
}

void Node::handle_rpdo(Pdo& p, const can::Frame& f) noexcept {
  if (f.len != p.bytes) {  // §7.2.2.2: not processed; EMCY 8210 (too short) / 8220 (too long)
    ++pdo_length_errors_;
    send_emcy(f.len < p.bytes ? 0x8210 : 0x8220,
              cia301::error_register::kGeneric | cia301::error_register::kCommunication);
    return;
  }
  std::array<std::uint64_t, 8> v{};
  for (std::size_t i = 0, bit = 0; i < p.mapped_count; ++i) {
    std::uint64_t x = 0;
    for (std::size_t b = 0; b < p.bits[i]; ++b, ++bit) {
      x |= static_cast<std::uint64_t>((static_cast<unsigned>(f.data[bit / 8]) >> (bit % 8)) & 1u)
           << b;
    }
    v[i] = x;
  }
  const auto type = static_cast<std::uint32_t>(od_[p.type].value);
  if (type <= cia301::pdo::kTransmissionSyncMax) {  // synchronous: act at the next SYNC
    p.pending_values = v;
    p.pending = true;
  } else {
    write_mapped(p, std::span<const std::uint64_t>(v.data(), p.mapped_count));
  }
}

void Node::handle_sync(const can::Frame& f, std::uint64_t now_ns) noexcept {
  std::uint8_t counter = 0;
  if (cia301::decode_sync(f, counter, pdo_format_) != Status::kOk) return;
  ++syncs_;
  if (nmt_ != NmtState::kOperational) return;
  ++sync_count_;
  on_sync_sample(now_ns);
  for (Pdo& p : pdos_) {
    if (p.rpdo || !pdo_valid(p)) continue;
    const auto type = static_cast<std::uint8_t>(od_[p.type].value);
    if (type != 0 && sync_count_ % type != 0) continue;
    std::array<std::uint64_t, 8> v{};
    for (std::size_t i = 0; i < p.mapped_count; ++i)
      v[i] = static_cast<std::uint64_t>(od_[p.mapped[i]].value);
    can::Frame out{};
    out.id = static_cast<std::uint32_t>(od_[p.cob].value) & 0x7FFu;
    out.len = static_cast<std::uint8_t>(p.bytes);  // 0..8: valid in both formats
    if (pdo_format_ == cia301::PdoFormat::kFdBrs) out.flags = can::flag::kFd | can::flag::kBrs;
    for (std::size_t i = 0, bit = 0; i < p.mapped_count; ++i) {
      for (std::size_t b = 0; b < p.bits[i]; ++b, ++bit) {
        out.data[bit / 8] =
            static_cast<std::uint8_t>(out.data[bit / 8] | (((v[i] >> b) & 1u) << (bit % 8)));
      }
    }
    // Type 0, synchronous acyclic (§7.2.2.2, Table 71): at a SYNC only after an event,
    // here a change of the mapped data since the last transmission.
    const auto end = out.data.begin() + static_cast<std::ptrdiff_t>(p.bytes);
    if (type == 0 && p.sent && std::equal(out.data.begin(), end, p.last.begin())) continue;
    std::copy(out.data.begin(), end, p.last.begin());
    p.sent = true;
    send(out);
  }
  if (sync_count_ >= cia301::pdo::kTransmissionSyncMax) sync_count_ = 0;
  for (Pdo& p : pdos_) {
    if (!p.rpdo || !p.pending) continue;
    p.pending = false;
    write_mapped(p, std::span<const std::uint64_t>(p.pending_values.data(), p.mapped_count));
  }
  on_sync_apply(now_ns);
}

void Node::send_emcy(std::uint16_t c, std::uint8_t error_register) noexcept {
  if (nmt_ != NmtState::kPreOperational && nmt_ != NmtState::kOperational) return;
  cia301::Emcy e{};
  e.node = node_;
  e.code = c;
  e.error_register = error_register;
  can::Frame f{};
  if (cia301::encode_emcy(e, f) == Status::kOk) {
    send(f);
    ++emcy_sent_;
  }
}

void Node::cycle_frames(std::vector<CycleFrame>& out) const {
  for (const Pdo& p : pdos_) {
    if (!pdo_valid(p)) continue;
    const auto type = static_cast<std::uint32_t>(od_[p.type].value);
    if (type > cia301::pdo::kTransmissionSyncMax) continue;
    out.push_back(
        CycleFrame{static_cast<std::uint32_t>(od_[p.cob].value) & 0x7FFu, p.bytes, p.rpdo});
  }
}

bool Node::rpdo_maps(std::uint16_t index, std::uint8_t sub,
                     std::uint16_t except_number) const noexcept {
  for (const Pdo& p : pdos_) {
    if (!p.rpdo || p.number == except_number) continue;
    for (std::size_t i = 0; i < p.mapped_count; ++i) {
      const ObjectDef& d = od_[p.mapped[i]].def;
      if (d.index == index && d.sub == sub) return true;
    }
  }
  return false;
}

std::uint32_t Node::check_device_write(const Object&, std::int64_t) noexcept { return 0; }
std::uint32_t Node::check_mapping(bool, std::uint16_t, std::span<const cia301::PdoEntry>) noexcept {
  return 0;
}
void Node::on_written(Object&) noexcept {}
void Node::on_nmt(NmtState, NmtState) noexcept {}
void Node::on_tick(std::uint64_t) noexcept {}
void Node::on_reset_application() noexcept {}
void Node::on_power_off() noexcept {}

void NodeRack::step(std::uint64_t now_ns) noexcept {
  for (;;) {
    const std::size_t n = port_->poll(rx_);
    for (std::size_t i = 0; i < n; ++i) {
      for (Node* node : nodes_) node->on_frame(rx_[i], now_ns);
    }
    if (n < rx_.size()) break;
  }
  for (Node* node : nodes_) node->tick(now_ns);
}

}  // namespace lwrctl::emulated
