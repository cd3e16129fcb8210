#pragma once
// The bus file's bit rates against the interfaces (issue 20 item 2), before any bus is
// opened: read each interface back over rtnetlink (hal/ports/socketcan can_netlink.hpp)
// and refuse a real CAN interface ("can") whose bit rate, data bit rate or FD mode differs
// from the file (kExitBitrateMismatch, nothing sent); or, with --set-bitrates, set them as
// `ip link set IFACE type can bitrate B [sample-point S] dbitrate D [dsample-point S] fd
// on|off` does, the link taken down and up again (needs CAP_NET_ADMIN; a refusal is
// kExitBitrateSet naming the interface and the kernel's error). A virtual interface
// (vcan, vxcan) has no bit timing: one line says so, and the run goes on. Sample points
// are set when the file gives them, not compared (the kernel picks the nearest one the
// controller's clock allows). Start-up code of the Linux program.
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "lwrctl/board/config_file.hpp"
#include "lwrctl/hal/can/can_netlink.hpp"

namespace lwrctl::board {

// The interface operations used here (RtNetlinkLinks: the kernel's; the tests' fake).
// errno results, 0 = success.
struct LinkControl {
  virtual ~LinkControl() = default;
  virtual int get_link(const std::string& iface, hal::can::netlink::LinkInfo& out) = 0;
  virtual int set_bittiming(const std::string& iface,
                            const hal::can::netlink::BitTimingRequest& r) = 0;
};

enum class BitrateVerdict {
  kMatch,     // a CAN interface with the file's bit rates and FD mode
  kVirtual,   // vcan / vxcan: no bit timing
  kMismatch,  // a CAN interface whose bit rate, data bit rate or FD mode differs
  kNotCan,    // another kind of interface
};
struct BitrateCheck {
  BitrateVerdict verdict = BitrateVerdict::kMatch;
  std::vector<std::string> lines;  // what to say, one line each, without the program's name
};
// The file's rates of `iface` (fd: the file's `fd`) against what the kernel reported.
// A CAN interface without IFLA_CAN_BITTIMING (never configured) has bit rate 0.
BitrateCheck compare_bitrates(const std::string& iface, const BusBitrate& want, bool fd,
                              const hal::can::netlink::LinkInfo& have);

// The request that sets `want` (fd: the file's `fd`).
hal::can::netlink::BitTimingRequest bittiming_request(const BusBitrate& want, bool fd);

struct BitrateResult {
  int rc = 0;  // kExitOk, kExitBus, kExitBitrateSet, kExitBitrateMismatch
  nlohmann::json record = nlohmann::json::array();  // per interface, for ctrl_summary.json
};
// Checks (set = false) or sets and checks (set = true) every interface, in order; stops at
// the first that fails. Prints "<prog>: ..." lines to `out` (what was found) and `err`
// (why it stops). An interface that cannot be read (no such device) is kExitBus, as
// opening it would be.
BitrateResult prepare_bitrates(const char* prog, LinkControl& links,
                               const std::vector<std::string>& ifaces,
                               const std::vector<BusBitrate>& rates, bool fd, bool set,
                               std::ostream& out, std::ostream& err);

// LinkControl over a NETLINK_ROUTE socket. open(): errno, 0 = success.
class RtNetlinkLinks final : public LinkControl {
 public:
  int open() { return nl_.open(); }
  int get_link(const std::string& iface, hal::can::netlink::LinkInfo& out) override {
    return nl_.get_link(iface.c_str(), out);
  }
  int set_bittiming(const std::string& iface,
                    const hal::can::netlink::BitTimingRequest& r) override {
    return nl_.set_bittiming(iface.c_str(), r);
  }

 private:
  hal::can::netlink::RtNetlink nl_;
};

}  // namespace lwrctl::board
