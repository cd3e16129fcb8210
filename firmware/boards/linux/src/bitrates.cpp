#include "lwrctl/board/bitrates.hpp"

#include <cerrno>
#include <cstring>

#include "lwrctl/board/loop.hpp"

namespace lwrctl::board {

namespace nl = hal::can::netlink;

namespace {

std::string on_off(bool b) { return b ? "on" : "off"; }

std::string rates_text(std::uint32_t bitrate, std::uint32_t data_bitrate, bool fd) {
  std::string s = "bit rate " + std::to_string(bitrate);
  if (fd) s += ", data bit rate " + std::to_string(data_bitrate);
  return s + ", FD " + on_off(fd);
}

std::string ip_link(const std::string& iface, const BusBitrate& w, bool fd) {
  std::string s = "ip link set " + iface + " type can bitrate " + std::to_string(w.bitrate);
  if (fd) s += " dbitrate " + std::to_string(w.data_bitrate);
  return s + " fd " + on_off(fd);
}

nlohmann::json have_json(const nl::LinkInfo& h) {
  nlohmann::json j = {{"kind", std::string(h.kind.data())}};
  if (h.link_class() == nl::LinkClass::kCan) {
    j["bitrate"] = h.bitrate;
    j["sample_point"] = h.sample_point;
    j["fd"] = h.fd();
    if (h.has_data_bittiming) {
      j["data_bitrate"] = h.data_bitrate;
      j["data_sample_point"] = h.data_sample_point;
    }
  }
  return j;
}

}  // namespace

nl::BitTimingRequest bittiming_request(const BusBitrate& w, bool fd) {
  nl::BitTimingRequest r;
  r.bitrate = w.bitrate;
  r.sample_point = w.sample_point;
  r.fd = fd;
  if (fd) {
    r.data_bitrate = w.data_bitrate;
    r.data_sample_point = w.data_sample_point;
  }
  return r;
}

BitrateCheck compare_bitrates(const std::string& iface, const BusBitrate& w, bool fd,
                              const nl::LinkInfo& h) {
  BitrateCheck c;
  const std::string kind = h.kind.data();
  switch (h.link_class()) {
    case nl::LinkClass::kVirtualCan:
      c.verdict = BitrateVerdict::kVirtual;
      return c;
    case nl::LinkClass::kOther:
      c.verdict = BitrateVerdict::kNotCan;
      c.lines.push_back(iface + " is not a CAN interface (kind '" +
                        (kind.empty() ? std::string("none") : kind) + "')");
      return c;
    case nl::LinkClass::kCan:
      break;
  }
  auto differs = [&](const char* what, const std::string& file, const std::string& have) {
    c.verdict = BitrateVerdict::kMismatch;
    c.lines.push_back(iface + ": " + what + ": the bus file says " + file + ", the interface has " +
                      have);
  };
  const std::uint32_t rate = h.has_bittiming ? h.bitrate : 0;
  if (rate != w.bitrate)
    differs("bit rate", std::to_string(w.bitrate),
            h.has_bittiming ? std::to_string(rate) : std::string("none set"));
  if (h.fd() != fd) differs("FD mode", on_off(fd), on_off(h.fd()));
  if (fd && h.fd()) {
    const std::uint32_t drate = h.has_data_bittiming ? h.data_bitrate : 0;
    if (drate != w.data_bitrate)
      differs("data bit rate", std::to_string(w.data_bitrate),
              h.has_data_bittiming ? std::to_string(drate) : std::string("none set"));
  }
  if (c.verdict == BitrateVerdict::kMatch)
    c.lines.push_back(iface + ": " + rates_text(w.bitrate, w.data_bitrate, fd) +
                      ", as the bus file says");
  return c;
}

BitrateResult prepare_bitrates(const char* prog, LinkControl& links,
                               const std::vector<std::string>& ifaces,
                               const std::vector<BusBitrate>& rates, bool fd, bool set,
                               std::ostream& out, std::ostream& err) {
  BitrateResult res;
  for (std::size_t i = 0; i < ifaces.size() && i < rates.size(); ++i) {
    const std::string& iface = ifaces[i];
    const BusBitrate& w = rates[i];
    nlohmann::json rec = {
        {"interface", iface}, {"file", {{"bitrate", w.bitrate}, {"fd", fd}}}, {"set", false}};
    if (fd) rec["file"]["data_bitrate"] = w.data_bitrate;
    nl::LinkInfo h;
    // The interface as the kernel has it (RTM_GETLINK), recorded; false: exit 7, nothing sent.
    auto read_link = [&]() {
      if (const int e = links.get_link(iface, h); e != 0) {
        err << prog << ": cannot read the link of " << iface
            << " (rtnetlink RTM_GETLINK): " << std::strerror(e) << "; nothing was sent\n";
        res.rc = kExitBus;
        return false;
      }
      rec["interface_read"] = have_json(h);
      return true;
    };
    if (!read_link()) return res;
    BitrateCheck c = compare_bitrates(iface, w, fd, h);
    if (c.verdict == BitrateVerdict::kVirtual) {
      out << prog << ": " << iface << " is a virtual CAN interface (" << h.kind.data()
          << "): it has no bit timing; bit rates not " << (set ? "set" : "checked") << " on it\n";
      rec["result"] = "virtual: no bit timing";
      res.record.push_back(rec);
      continue;
    }
    if (c.verdict == BitrateVerdict::kNotCan) {
      err << prog << ": " << c.lines.front() << "; nothing was sent\n";
      res.rc = kExitBus;
      return res;
    }
    if (set) {
      if (const int e = links.set_bittiming(iface, bittiming_request(w, fd)); e != 0) {
        err << prog << ": --set-bitrates: " << iface << ": " << ip_link(iface, w, fd)
            << " refused by the kernel: " << std::strerror(e)
            << (e == EPERM ? " (needs CAP_NET_ADMIN)" : "") << "; nothing was sent\n";
        res.rc = kExitBitrateSet;
        return res;
      }
      rec["set"] = true;
      // What the kernel made of it: read back and compared as without the option.
      if (!read_link()) return res;
      c = compare_bitrates(iface, w, fd, h);
      out << prog << ": " << iface << ": set " << rates_text(w.bitrate, w.data_bitrate, fd)
          << " (link down, bit timing, link up)\n";
    }
    if (c.verdict != BitrateVerdict::kMatch) {
      for (const std::string& l : c.lines) err << prog << ": " << l << "\n";
      err << prog << ": the interface's bit timing differs from the bus file ("
          << (set ? "after --set-bitrates" : ip_link(iface, w, fd) + ", or --set-bitrates")
          << "); nothing was sent\n";
      rec["result"] = "differs";
      res.record.push_back(rec);
      res.rc = kExitBitrateMismatch;
      return res;
    }
    out << prog << ": " << c.lines.front() << "\n";
    rec["result"] = "as the bus file says";
    res.record.push_back(rec);
  }
  return res;
}

}  // namespace lwrctl::board
