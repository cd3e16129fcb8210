// The bus file's bit rates against the interfaces (issue 20 item 2, bitrates.hpp): the
// comparison of the file's values with what RTM_GETLINK reported, and the start-up step
// with a fake kernel (LinkControl) that records what was asked of it: a CAN interface that
// differs is refused before anything is set or sent, --set-bitrates sets it, a refusal
// (EPERM) names the interface and the error, a virtual interface gets its one line.
#include "lwrctl/board/bitrates.hpp"

#include <gtest/gtest.h>

#include <cerrno>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "lwrctl/board/loop.hpp"

using namespace lwrctl::board;
namespace nl = lwrctl::hal::can::netlink;

namespace {

nl::LinkInfo link(const char* kind, std::uint32_t rate = 0, bool fd = false,
                  std::uint32_t drate = 0) {
  nl::LinkInfo l;
  std::strncpy(l.kind.data(), kind, l.kind.size() - 1);
  l.has_bittiming = rate != 0;
  l.bitrate = rate;
  l.has_data_bittiming = drate != 0;
  l.data_bitrate = drate;
  l.has_ctrlmode = true;
  l.ctrlmode = fd ? 0x20u : 0u;  // CAN_CTRLMODE_FD
  return l;
}

const BusBitrate kFd{1'000'000, 0, 5'000'000, 0};
const BusBitrate kClassic{500'000, 875, 0, 0};

TEST(BoardBitrates, CompareTable) {
  struct Case {
    const char* what;
    BusBitrate want;
    bool fd;
    nl::LinkInfo have;
    BitrateVerdict verdict;
    std::vector<std::string> lines;  // substrings, one per line
  };
  const Case cases[] = {
      {"fd, as the file",
       kFd,
       true,
       link("can", 1'000'000, true, 5'000'000),
       BitrateVerdict::kMatch,
       {"can0: bit rate 1000000, data bit rate 5000000, FD on, as the bus file says"}},
      {"classic, as the file",
       kClassic,
       false,
       link("can", 500'000),
       BitrateVerdict::kMatch,
       {"can0: bit rate 500000, FD off, as the bus file says"}},
      {"bit rate differs",
       kFd,
       true,
       link("can", 500'000, true, 5'000'000),
       BitrateVerdict::kMismatch,
       {"can0: bit rate: the bus file says 1000000, the interface has 500000"}},
      {"data bit rate differs",
       kFd,
       true,
       link("can", 1'000'000, true, 2'000'000),
       BitrateVerdict::kMismatch,
       {"can0: data bit rate: the bus file says 5000000, the interface has 2000000"}},
      {"FD off on the interface",
       kFd,
       true,
       link("can", 1'000'000, false),
       BitrateVerdict::kMismatch,
       {"can0: FD mode: the bus file says on, the interface has off"}},
      {"FD on, file classic",
       kClassic,
       false,
       link("can", 500'000, true, 2'000'000),
       BitrateVerdict::kMismatch,
       {"can0: FD mode: the bus file says off, the interface has on"}},
      {"never configured",
       kFd,
       true,
       link("can", 0, true, 0),
       BitrateVerdict::kMismatch,
       {"can0: bit rate: the bus file says 1000000, the interface has none set",
        "can0: data bit rate: the bus file says 5000000, the interface has none set"}},
      {"vcan", kFd, true, link("vcan"), BitrateVerdict::kVirtual, {}},
      {"vxcan", kFd, true, link("vxcan"), BitrateVerdict::kVirtual, {}},
      {"not CAN",
       kFd,
       true,
       link("dummy"),
       BitrateVerdict::kNotCan,
       {"can0 is not a CAN interface (kind 'dummy')"}},
      {"no kind",
       kFd,
       true,
       link(""),
       BitrateVerdict::kNotCan,
       {"can0 is not a CAN interface (kind 'none')"}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    const BitrateCheck r = compare_bitrates("can0", c.want, c.fd, c.have);
    EXPECT_EQ(r.verdict, c.verdict);
    ASSERT_EQ(r.lines.size(), c.lines.size());
    for (std::size_t i = 0; i < c.lines.size(); ++i)
      EXPECT_NE(r.lines[i].find(c.lines[i]), std::string::npos) << r.lines[i];
  }
}

TEST(BoardBitrates, RequestCarriesTheFileValues) {
  const nl::BitTimingRequest fd =
      bittiming_request(BusBitrate{1'000'000, 800, 5'000'000, 750}, true);
  EXPECT_EQ(fd.bitrate, 1'000'000u);
  EXPECT_EQ(fd.sample_point, 800u);
  EXPECT_TRUE(fd.fd);
  EXPECT_EQ(fd.data_bitrate, 5'000'000u);
  EXPECT_EQ(fd.data_sample_point, 750u);
  const nl::BitTimingRequest classic = bittiming_request(kClassic, false);
  EXPECT_EQ(classic.bitrate, 500'000u);
  EXPECT_EQ(classic.sample_point, 875u);
  EXPECT_FALSE(classic.fd);
  EXPECT_EQ(classic.data_bitrate, 0u);
}

// A kernel: links by name; set_bittiming changes them as the kernel would (or fails).
struct FakeLinks final : LinkControl {
  std::map<std::string, nl::LinkInfo> links;
  int set_error = 0;
  std::vector<std::string> calls;
  int get_link(const std::string& iface, nl::LinkInfo& out) override {
    calls.push_back("get " + iface);
    const auto it = links.find(iface);
    if (it == links.end()) return ENODEV;
    out = it->second;
    return 0;
  }
  int set_bittiming(const std::string& iface, const nl::BitTimingRequest& r) override {
    calls.push_back("set " + iface);
    if (set_error != 0) return set_error;
    links[iface] = link("can", r.bitrate, r.fd, r.fd ? r.data_bitrate : 0);
    return 0;
  }
};

struct Outcome {
  BitrateResult r;
  std::string out, err;
};
Outcome prepare(FakeLinks& k, const std::vector<std::string>& ifaces, bool set) {
  std::ostringstream out, err;
  Outcome run;
  run.r = prepare_bitrates("lwrctl-board", k, ifaces, {kFd, kFd}, true, set, out, err);
  run.out = out.str();
  run.err = err.str();
  return run;
}

TEST(BoardBitrates, MismatchIsRefusedBeforeAnythingIsSet) {
  FakeLinks k;
  k.links["can0"] = link("can", 1'000'000, true, 5'000'000);
  k.links["can1"] = link("can", 500'000, true, 5'000'000);
  const Outcome r = prepare(k, {"can0", "can1"}, false);
  EXPECT_EQ(r.r.rc, kExitBitrateMismatch);
  EXPECT_NE(r.err.find("can1: bit rate: the bus file says 1000000, the interface has 500000"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("nothing was sent"), std::string::npos);
  EXPECT_EQ(k.calls, (std::vector<std::string>{"get can0", "get can1"}));  // nothing set
}

TEST(BoardBitrates, SetBitratesSetsAndReadsBack) {
  FakeLinks k;
  k.links["can0"] = link("can", 0, false);
  k.links["can1"] = link("can", 500'000, true, 2'000'000);
  const Outcome r = prepare(k, {"can0", "can1"}, true);
  EXPECT_EQ(r.r.rc, kExitOk) << r.err;
  EXPECT_EQ(k.calls, (std::vector<std::string>{"get can0", "set can0", "get can0", "get can1",
                                               "set can1", "get can1"}));
  EXPECT_NE(r.out.find("can1: set bit rate 1000000, data bit rate 5000000, FD on"),
            std::string::npos)
      << r.out;
  ASSERT_EQ(r.r.record.size(), 2u);
  EXPECT_EQ(r.r.record[1]["set"], true);
  EXPECT_EQ(r.r.record[1]["interface_read"]["bitrate"], 1'000'000);
}

TEST(BoardBitrates, SetRefusedNamesInterfaceAndError) {
  FakeLinks k;
  k.links["can0"] = link("can", 0, false);
  k.set_error = EPERM;
  const Outcome r = prepare(k, {"can0"}, true);
  EXPECT_EQ(r.r.rc, kExitBitrateSet);
  EXPECT_NE(r.err.find("can0"), std::string::npos);
  EXPECT_NE(r.err.find(std::strerror(EPERM)), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("CAP_NET_ADMIN"), std::string::npos) << r.err;
}

TEST(BoardBitrates, VirtualInterfacesSayNotCheckedAndGoOn) {
  for (const bool set : {false, true}) {
    SCOPED_TRACE(set ? "--set-bitrates" : "check");
    FakeLinks k;
    k.links["vcan0"] = link("vcan");
    k.links["vcan2"] = link("vcan");
    const Outcome r = prepare(k, {"vcan0", "vcan2"}, set);
    EXPECT_EQ(r.r.rc, kExitOk);
    const std::string line =
        std::string("vcan2 is a virtual CAN interface (vcan): it has no bit ") +
        "timing; bit rates not " + (set ? "set" : "checked") + " on it";
    EXPECT_NE(r.out.find("vcan0 is a virtual"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find(line), std::string::npos) << r.out;
    EXPECT_EQ(k.calls, (std::vector<std::string>{"get vcan0", "get vcan2"}));  // nothing set
  }
}

TEST(BoardBitrates, MissingOrNonCanInterfaceIsABusError) {
  FakeLinks k;
  k.links["eth0"] = link("");
  Outcome r = prepare(k, {"can0"}, false);
  EXPECT_EQ(r.r.rc, kExitBus);
  EXPECT_NE(r.err.find("can0"), std::string::npos);
  EXPECT_NE(r.err.find(std::strerror(ENODEV)), std::string::npos) << r.err;
  r = prepare(k, {"eth0"}, true);
  EXPECT_EQ(r.r.rc, kExitBus);
  EXPECT_NE(r.err.find("eth0 is not a CAN interface"), std::string::npos) << r.err;
  EXPECT_EQ(k.calls.back(), "get eth0");  // not set
}

}  // namespace
