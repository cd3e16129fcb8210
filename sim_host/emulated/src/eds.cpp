#include "lwrctl/emulated/eds.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace lwrctl::emulated::eds {

namespace {

std::string trim(std::string_view s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a])) != 0) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1])) != 0) --b;
  return std::string(s.substr(a, b - a));
}
std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

struct Key {
  std::string value;
  int line{0};
};
struct Section {
  std::string name;  // as written
  int line{0};
  std::map<std::string, Key> keys;  // lower-case key
};

struct Range {
  std::int64_t lo, hi;
};
std::optional<Range> range_of(std::uint16_t t) {
  switch (t) {
    case kBoolean:
      return Range{0, 1};
    case kInteger8:
      return Range{-128, 127};
    case kInteger16:
      return Range{-32768, 32767};
    case kInteger32:
      return Range{std::numeric_limits<std::int32_t>::min(),
                   std::numeric_limits<std::int32_t>::max()};
    case kUnsigned8:
      return Range{0, 255};
    case kUnsigned16:
      return Range{0, 65535};
    case kUnsigned32:
      return Range{0, 0xFFFFFFFFll};
    case kInteger64:
      return Range{std::numeric_limits<std::int64_t>::min(),
                   std::numeric_limits<std::int64_t>::max()};
    case kUnsigned64:
      return Range{0, std::numeric_limits<std::int64_t>::max()};  // held in int64
    default:
      return std::nullopt;
  }
}

class Parser {
 public:
  Parser(std::string_view text, std::string name) : name_(std::move(name)) { split(text); }
  File run();

 private:
  [[noreturn]] void fail(const std::string& section, int line, const std::string& what) const {
    throw Error(name_, section, line, what);
  }
  void split(std::string_view text);
  const Section* section(const std::string& name) const {
    const auto it = sections_.find(lower(name));
    return it == sections_.end() ? nullptr : &it->second;
  }
  const Key* key(const Section& s, const char* k) const {
    const auto it = s.keys.find(lower(k));
    return it == s.keys.end() ? nullptr : &it->second;
  }
  const Key& need(const Section& s, const char* k) const {
    const Key* v = key(s, k);
    if (v == nullptr) fail(s.name, s.line, std::string("missing key ") + k);
    return *v;
  }
  // An unsigned number (no $NODEID): decimal, 0x hex, leading-0 octal.
  std::uint64_t number(const Section& s, const char* k, const Key& v, std::uint64_t max) const;
  Value value(const Section& s, const char* k, const Key& v, std::uint16_t type) const;
  void no_node_id(const Section& s) const;
  Entry entry(const Section& s, std::uint16_t index, std::uint8_t sub) const;

  std::string name_;
  std::map<std::string, Section> sections_;  // lower-case name
};

void Parser::split(std::string_view text) {
  Section* cur = nullptr;
  int n = 0;
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t nl = text.find('\n', at);
    const std::string_view raw =
        text.substr(at, nl == std::string_view::npos ? std::string_view::npos : nl - at);
    at = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
    ++n;
    const std::string line = trim(raw);
    if (line.empty() || line[0] == ';') continue;
    if (line.front() == '[') {
      if (line.back() != ']')
        fail(cur ? cur->name : "", n, "section header without ']': " + line.substr(0, 40));
      const std::string name = trim(line.substr(1, line.size() - 2));
      const auto [it, fresh] = sections_.try_emplace(lower(name), Section{name, n, {}});
      if (!fresh)
        fail(name, n, "duplicate section (first at line " + std::to_string(it->second.line) + ")");
      cur = &it->second;
      continue;
    }
    const auto eq = line.find('=');
    if (eq == std::string::npos)
      fail(cur ? cur->name : "", n, "expected key=value: " + line.substr(0, 40));
    if (cur == nullptr) fail("", n, "key before the first section");
    const std::string k = trim(line.substr(0, eq));
    const auto [it, fresh] = cur->keys.try_emplace(lower(k), Key{trim(line.substr(eq + 1)), n});
    if (!fresh)
      fail(cur->name, n,
           "duplicate key " + k + " (first at line " + std::to_string(it->second.line) + ")");
  }
}

std::uint64_t Parser::number(const Section& s, const char* k, const Key& v,
                             std::uint64_t max) const {
  const std::string& t = v.value;
  if (t.find("$NODEID") != std::string::npos || lower(t).find("$nodeid") != std::string::npos) {
    fail(s.name, v.line,
         std::string(k) + " = '" + t +
             "': $NODEID is allowed only in DefaultValue, LowLimit, HighLimit");
  }
  std::size_t used = 0;
  unsigned long long x = 0;
  const bool digits = !t.empty() && std::isdigit(static_cast<unsigned char>(t[0])) != 0;
  try {
    if (digits) x = std::stoull(t, &used, 0);  // base 0: 0x hex, leading 0 octal, else decimal
  } catch (const std::exception&) {
    used = 0;
  }
  if (!digits || used != t.size())
    fail(s.name, v.line, std::string(k) + " = '" + t.substr(0, 40) + "': not a number");
  if (x > max)
    fail(s.name, v.line, std::string(k) + " = '" + t + "': above " + std::to_string(max));
  return x;
}

// §4.6.3: "$NODEID+0x180" (or "0x180+$NODEID", or "$NODEID"); a signed number otherwise.
Value Parser::value(const Section& s, const char* k, const Key& v, std::uint16_t type) const {
  std::string t;
  for (char c : v.value) {
    if (std::isspace(static_cast<unsigned char>(c)) == 0) t += c;
  }
  Value out{};
  const std::string lt = lower(t);
  const auto pos = lt.find("$nodeid");
  std::string rest = t;
  if (pos != std::string::npos) {
    out.node_id = true;
    if (pos == 0) {
      rest = t.substr(7);
      if (!rest.empty()) {
        if (rest[0] != '+')
          fail(s.name, v.line, std::string(k) + " = '" + v.value + "': expected $NODEID+<number>");
        rest = rest.substr(1);
      }
    } else {
      if (pos + 7 != t.size() || t[pos - 1] != '+')
        fail(
            s.name, v.line,
            std::string(k) + " = '" + v.value + "': expected $NODEID+<number> or <number>+$NODEID");
      rest = t.substr(0, pos - 1);
    }
    if (rest.find('$') != std::string::npos)
      fail(s.name, v.line, std::string(k) + " = '" + v.value + "': $NODEID twice");
    if (rest.empty()) rest = "0";
  }
  bool neg = !rest.empty() && rest[0] == '-';
  if (neg && out.node_id)
    fail(s.name, v.line, std::string(k) + " = '" + v.value + "': expected $NODEID+<number>");
  Key unsigned_part{neg ? rest.substr(1) : rest, v.line};
  const std::uint64_t mag = number(s, k, unsigned_part, 0x8000000000000000ull);
  if (!neg && mag > 0x7FFFFFFFFFFFFFFFull)
    fail(s.name, v.line, std::string(k) + " = '" + v.value + "': too large");
  out.base = neg ? static_cast<std::int64_t>(0 - mag) : static_cast<std::int64_t>(mag);
  const auto r = range_of(type);
  // With $NODEID the value must fit for node-IDs 1..127 (CiA 301 §7.3.2.2 / 7.5.2).
  const std::int64_t lo = out.base + (out.node_id ? 1 : 0), hi = out.base + (out.node_id ? 127 : 0);
  if (r && (lo < r->lo || hi > r->hi)) {
    fail(s.name, v.line,
         std::string(k) + " = '" + v.value + "': outside " + data_type_name(type) + " [" +
             std::to_string(r->lo) + ", " + std::to_string(r->hi) + "]" +
             (out.node_id ? " for a node-ID 1..127" : ""));
  }
  return out;
}

void Parser::no_node_id(const Section& s) const {
  for (const auto& [k, v] : s.keys) {
    if (k == "defaultvalue" || k == "lowlimit" || k == "highlimit" || k == "parametername")
      continue;
    if (lower(v.value).find("$nodeid") != std::string::npos) {
      fail(s.name, v.line,
           "'" + v.value + "': $NODEID is allowed only in DefaultValue, LowLimit, HighLimit");
    }
  }
}

Entry Parser::entry(const Section& s, std::uint16_t index, std::uint8_t sub) const {
  no_node_id(s);
  Entry e;
  e.index = index;
  e.sub = sub;
  e.section = s.name;
  e.line = s.line;
  e.name = need(s, "ParameterName").value;
  if (const Key* ot = key(s, "ObjectType")) {
    if (number(s, "ObjectType", *ot, 0xFF) != 0x7)
      fail(s.name, ot->line, "ObjectType of a value must be 0x7 (VAR)");
  }
  const Key& dt = need(s, "DataType");
  e.data_type = static_cast<std::uint16_t>(number(s, "DataType", dt, 0xFFFF));
  if (data_type_name(e.data_type) == nullptr)
    fail(s.name, dt.line, "DataType = '" + dt.value + "': unknown data type");
  const Key& at = need(s, "AccessType");
  e.access = lower(at.value);
  static const std::set<std::string> kAccess{"ro", "wo", "rw", "rwr", "rww", "const"};
  if (kAccess.count(e.access) == 0) {
    fail(s.name, at.line,
         "AccessType = '" + at.value + "': expected ro, wo, rw, rwr, rww or const");
  }
  if (const Key* pm = key(s, "PDOMapping")) e.pdo_mapping = number(s, "PDOMapping", *pm, 1) == 1;
  const bool integer = is_integer(e.data_type);
  if (const Key* d = key(s, "DefaultValue")) {
    e.default_text = d->value;
    if (integer && !d->value.empty()) e.default_value = value(s, "DefaultValue", *d, e.data_type);
  }
  if (const Key* l = key(s, "LowLimit"); l != nullptr && integer && !l->value.empty()) {
    e.low_limit = value(s, "LowLimit", *l, e.data_type);
  }
  if (const Key* h = key(s, "HighLimit"); h != nullptr && integer && !h->value.empty()) {
    e.high_limit = value(s, "HighLimit", *h, e.data_type);
  }
  return e;
}

File Parser::run() {
  File f;
  f.path = name_;
  if (const Section* fi = section("FileInfo")) {
    for (const auto& [k, v] : fi->keys) f.file_info[k] = v.value;
  } else {
    fail("FileInfo", 0, "missing section [FileInfo]");
  }
  const Section* di = section("DeviceInfo");
  if (di == nullptr) fail("DeviceInfo", 0, "missing section [DeviceInfo]");
  f.device.vendor_name = key(*di, "VendorName") ? key(*di, "VendorName")->value : "";
  f.device.product_name = key(*di, "ProductName") ? key(*di, "ProductName")->value : "";
  f.device.vendor_number = static_cast<std::uint32_t>(
      number(*di, "VendorNumber", need(*di, "VendorNumber"), 0xFFFFFFFF));
  f.device.product_number = static_cast<std::uint32_t>(
      number(*di, "ProductNumber", need(*di, "ProductNumber"), 0xFFFFFFFF));
  f.device.revision_number = static_cast<std::uint32_t>(
      number(*di, "RevisionNumber", need(*di, "RevisionNumber"), 0xFFFFFFFF));
  std::set<std::uint16_t> seen;
  for (const char* list : {"MandatoryObjects", "OptionalObjects", "ManufacturerObjects"}) {
    const Section* l = section(list);
    if (l == nullptr) {
      if (std::string(list) == "MandatoryObjects")
        fail(list, 0, "missing section [MandatoryObjects]");
      continue;
    }
    const Key& cnt = need(*l, "SupportedObjects");
    const auto n = number(*l, "SupportedObjects", cnt, 0xFFFF);
    if (l->keys.size() != n + 1) {
      fail(l->name, cnt.line,
           "SupportedObjects=" + cnt.value + " but " + std::to_string(l->keys.size() - 1) +
               " objects are listed");
    }
    for (std::uint64_t i = 1; i <= n; ++i) {
      const std::string ks = std::to_string(i);
      const Key& k = need(*l, ks.c_str());
      const auto index = static_cast<std::uint16_t>(number(*l, ks.c_str(), k, 0xFFFF));
      if (!seen.insert(index).second) fail(l->name, k.line, "object " + k.value + " listed twice");
      char hex[8];
      std::snprintf(hex, sizeof hex, "%04X", index);
      const Section* os = section(hex);
      if (os == nullptr)
        fail(l->name, k.line, "object " + k.value + " has no section [" + hex + "]");
      Object o;
      o.index = index;
      o.section = os->name;
      o.line = os->line;
      o.name = need(*os, "ParameterName").value;
      std::uint64_t type = 0x7;
      if (const Key* ot = key(*os, "ObjectType")) type = number(*os, "ObjectType", *ot, 0xFF);
      if (type == 0x7) {
        o.type = ObjectType::kVar;
        o.entries.push_back(entry(*os, index, 0));
      } else if (type == 0x8 || type == 0x9) {
        no_node_id(*os);
        o.type = type == 0x8 ? ObjectType::kArray : ObjectType::kRecord;
        const Key& sn = need(*os, "SubNumber");
        const auto subs = number(*os, "SubNumber", sn, 255);
        // The sub-index sections [XXXXsubY], Y hex without leading zeros (§4.6.5).
        const std::string prefix = lower(std::string(hex) + "sub");
        for (const auto& [name, sec] : sections_) {
          if (name.rfind(prefix, 0) != 0) continue;
          Key y{name.substr(prefix.size()), sec.line};
          y.value = "0x" + y.value;
          const auto sub = static_cast<std::uint8_t>(number(sec, "sub-index", y, 0xFF));
          o.entries.push_back(entry(sec, index, sub));
        }
        std::sort(o.entries.begin(), o.entries.end(),
                  [](const Entry& a, const Entry& b) { return a.sub < b.sub; });
        if (o.entries.size() != subs) {
          fail(os->name, sn.line,
               "SubNumber=" + sn.value + " but " + std::to_string(o.entries.size()) + " [" + hex +
                   "subY] sections");
        }
        if (o.entries.empty() || o.entries.front().sub != 0)
          fail(os->name, os->line, "no sub-index 0");
        if (o.type == ObjectType::kArray) {
          for (const Entry& e : o.entries) {
            if (e.sub != 0 && e.data_type != o.entries.back().data_type) {
              fail(e.section, e.line, "the sub-indices of an ARRAY have one data type");
            }
          }
        }
      } else {
        fail(os->name, key(*os, "ObjectType")->line,
             "ObjectType = '" + key(*os, "ObjectType")->value +
                 "': expected 0x7 (VAR), 0x8 (ARRAY) or 0x9 (RECORD)");
      }
      f.objects.push_back(std::move(o));
    }
  }
  std::sort(f.objects.begin(), f.objects.end(),
            [](const Object& a, const Object& b) { return a.index < b.index; });
  // A section for an object no list names would be silently ignored: refuse it.
  for (const auto& [name, sec] : sections_) {
    if (name.size() < 4 || std::isxdigit(static_cast<unsigned char>(name[0])) == 0) continue;
    const std::string idx = name.substr(0, 4);
    if (idx.find_first_not_of("0123456789abcdef") != std::string::npos) continue;
    const auto index = static_cast<std::uint16_t>(std::stoul(idx, nullptr, 16));
    if (seen.count(index) == 0)
      fail(sec.name, sec.line, "object section not listed in an object list");
  }
  return f;
}

}  // namespace

Error::Error(const std::string& file, const std::string& section, int line, const std::string& what)
    : std::runtime_error(file + ":" + std::to_string(line) + ": [" + section + "]: " + what),
      file_(file),
      section_(section),
      line_(line) {}

const char* data_type_name(std::uint16_t t) noexcept {
  switch (t) {
    case kBoolean:
      return "BOOLEAN";
    case kInteger8:
      return "INTEGER8";
    case kInteger16:
      return "INTEGER16";
    case kInteger32:
      return "INTEGER32";
    case kUnsigned8:
      return "UNSIGNED8";
    case kUnsigned16:
      return "UNSIGNED16";
    case kUnsigned32:
      return "UNSIGNED32";
    case kReal32:
      return "REAL32";
    case kVisibleString:
      return "VISIBLE_STRING";
    case kOctetString:
      return "OCTET_STRING";
    case kUnicodeString:
      return "UNICODE_STRING";
    case kReal64:
      return "REAL64";
    case kInteger64:
      return "INTEGER64";
    case kUnsigned64:
      return "UNSIGNED64";
    default:
      return nullptr;
  }
}

bool is_integer(std::uint16_t t) noexcept { return range_of(t).has_value(); }

const Object* File::find(std::uint16_t index) const noexcept {
  for (const Object& o : objects) {
    if (o.index == index) return &o;
  }
  return nullptr;
}
const Entry* File::find(std::uint16_t index, std::uint8_t sub) const noexcept {
  const Object* o = find(index);
  if (o == nullptr) return nullptr;
  for (const Entry& e : o->entries) {
    if (e.sub == sub) return &e;
  }
  return nullptr;
}

File parse(std::string_view text, const std::string& name) { return Parser(text, name).run(); }

File load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(path, "", 0, "cannot be read");
  std::ostringstream s;
  s << in.rdbuf();
  return parse(s.str(), path);
}

}  // namespace lwrctl::emulated::eds
