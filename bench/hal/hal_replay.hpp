#pragma once
// Shared by the HAL per-cycle benchmark (bench_hal.cpp) and its callgrind driver
// (hal_callgrind.cpp): the hal's JointDrives master brought up to kActive against the 7
// emulated CiA 402 drives and the force sensor (sim_host/emulated) on the in-process bus,
// then a recording of the frames the nodes send in each of N cycles, with the emulated
// plant holding the N closed-loop states of bench/step (step_cases.hpp). The benchmark
// replays them: before each cycle, untimed, one extra port puts the recorded frames of
// cycle k into the master's receive queue, exactly as the nodes would have; the timed
// region is then only the master's work (read(), step(), write()). The nodes are not
// stepped during the replay, so none of their work is counted.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#include "lwrctl/hal/cia301/nmt.hpp"
#include "lwrctl/hal/joint_drives.hpp"
#include "step_cases.hpp"

namespace lwrctl::bench::hal_cycle {

namespace hal = lwrctl::hal;
namespace can = lwrctl::hal::can;
namespace em = lwrctl::emulated;

inline constexpr std::uint64_t kCycleNs = 1'000'000;
inline constexpr std::uint32_t kRatedMnm = 176'000;
inline constexpr std::uint8_t kSensorNode = 8;
// Closed-loop states per pass (the Case III states of lwrctl_bench_step, seed 23). A
// multiple of the drives' 20 ms heartbeat period, so that looping over the recording
// keeps every heartbeat 20 ms after the previous one.
inline constexpr int kStates = 1000;
inline constexpr std::uint64_t kStatesSeed = 23;

// The frames the master receives in one cycle: 7 x (TPDO1, TPDO2), the sensor's TPDO1
// and TPDO2 (the facade does not decode them, but it has to look at them), and in every
// 20th cycle the 7 heartbeats.
struct CycleFrames {
  std::array<can::Frame, 32> frame{};
  std::size_t count{0};
};

class Replay {
 public:
  // Brings the master up with the live nodes, starts the sensor, records kStates cycles
  // and switches to replay. false (and `why`) when any step fails.
  bool setup(const std::vector<State>& states, std::string& why) {
    if (states.size() != static_cast<std::size_t>(kStates))
      return fail(why, "state generation failed");
    master_ = bus_.attach();
    nodes_port_ = bus_.attach();
    peer_ = bus_.attach();
    if (master_ == nullptr || nodes_port_ == nullptr || peer_ == nullptr)
      return fail(why, "bus ports");
    rack_ = std::make_unique<em::NodeRack>(*nodes_port_);
    for (std::uint8_t j = 0; j < hal::kJointCount; ++j) {
      em::DriveConfig c{};
      c.node = static_cast<std::uint8_t>(j + 1);
      c.joint = j;
      c.rated_torque_mnm = kRatedMnm;
      drives_.push_back(std::make_unique<em::EmulatedDrive>(*nodes_port_, plant_, c));
      rack_->add(*drives_.back());
    }
    sensor_ = std::make_unique<em::EmulatedForceSensor>(*nodes_port_, force_, em::SensorConfig{});
    rack_->add(*sensor_);
    for (auto& d : drives_) d->power_on(now_);
    sensor_->power_on(now_);
    (void)bus_.deliver(now_);  // boot-ups: the master attaches after the nodes were powered
    discard(*master_);
    discard(*peer_);

    hal::JointDrivesConfig cfg = hal::single_bus();
    for (std::size_t j = 0; j < hal::kJointCount; ++j) {
      cfg.rated_torque_mnm[j] = kRatedMnm;
      cfg.increments_per_rad[j] = drives_[j]->increments_per_rad();
      cfg.velocity_units_per_rad_s[j] = drives_[j]->increments_per_rad();  // 0x606C in increments/s
    }
    if (jd_.init(*master_, cfg) != hal::Status::kOk) return fail(why, "init");
    if (jd_.configure(now_) != hal::Status::kOk) return fail(why, "configure");
    if (!live_until(hal::DrivesState::kInactive, 1000))
      return fail(why, "configuration did not complete");
    if (jd_.activate(now_) != hal::Status::kOk) return fail(why, "activate");
    if (!live_until(hal::DrivesState::kActive, 100))
      return fail(why, "activation did not complete");
    // The facade starts only the drives; the sensor's owner starts node 8.
    can::Frame start{};
    if (hal::cia301::encode_nmt(hal::cia301::NmtCommand::kStart, kSensorNode, start) !=
            hal::Status::kOk ||
        peer_->send(start) != hal::Status::kOk) {
      return fail(why, "sensor start");
    }
    for (int i = 0; i < 40; ++i) {  // settle: sensor operational, heartbeats running
      if (!live_cycle(nullptr, nullptr)) return fail(why, "live cycle failed");
    }

    // Recording: the plant holds state k when the nodes sample at SYNC k; what they send
    // reaches the master at the start of the next cycle.
    frames_.assign(states.size(), CycleFrames{});
    for (std::size_t k = 0; k <= states.size(); ++k) {
      if (!live_cycle(k < states.size() ? &states[k] : nullptr,
                      k > 0 ? &frames_[k - 1] : nullptr)) {
        return fail(why, "recording cycle failed");
      }
    }
    for (const CycleFrames& c : frames_) {
      if (c.count < 2 * hal::kJointCount + 2) return fail(why, "a recorded cycle lacks PDOs");
    }
    // Replay: the nodes' and the peer's ports accept nothing any more (only 29-bit
    // identifiers pass this filter; CANopen uses 11-bit ones), so delivering the
    // master's frames costs no copies into their queues; the nodes are not stepped.
    const std::array<can::Filter, 1> none = {{{0, 0, true}}};
    if (nodes_port_->set_filters(none) != hal::Status::kOk ||
        peer_->set_filters(none) != hal::Status::kOk) {
      return fail(why, "filters");
    }
    // What the nodes sent after the last recorded SYNC is not part of any replayed cycle.
    (void)bus_.deliver(now_);
    discard(*master_);
    return true;
  }

  // Untimed part of a replayed cycle: advance the time by one cycle, queue cycle k's
  // recorded frames on the peer and deliver them (with the master's frames of the
  // previous write(), which nobody receives) into the master's receive queue.
  void fill(std::size_t k) noexcept {
    now_ += kCycleNs;
    const CycleFrames& c = frames_[k % frames_.size()];
    for (std::size_t i = 0; i < c.count; ++i) (void)peer_->send(c.frame[i]);
    (void)bus_.deliver(now_);
  }

  [[nodiscard]] hal::Status read() noexcept { return jd_.read(now_, fb_); }
  [[nodiscard]] hal::Status write(const std::array<double, hal::kJointCount>& torque) noexcept {
    return jd_.write(now_, torque);
  }
  // A replayed cycle went as live: every drive's TPDO1 decoded, still in torque control.
  [[nodiscard]] bool cycle_ok() const noexcept {
    return fb_.fresh == (1u << hal::kJointCount) - 1u && jd_.state() == hal::DrivesState::kActive;
  }

  [[nodiscard]] const hal::JointFeedback& feedback() const noexcept { return fb_; }
  [[nodiscard]] const hal::JointDrives& drives() const noexcept { return jd_; }
  [[nodiscard]] const CycleFrames& recorded(std::size_t k) const noexcept {
    return frames_[k % frames_.size()];
  }

 private:
  static bool fail(std::string& why, const char* what) {
    why = what;
    return false;
  }
  // NMT, SYNC, RPDO1 and SDO requests: what the master itself sends.
  static bool from_master(const can::Frame& f) noexcept {
    return f.id == 0x000 || f.id == 0x080 || (f.id >= 0x200 && f.id < 0x280) ||
           (f.id >= 0x600 && f.id < 0x680);
  }
  static void discard(can::InprocPort& p) noexcept {
    std::array<can::Frame, 64> buf{};
    while (p.poll(buf) == buf.size()) {
    }
  }

  // One live cycle, as the emulated rig of tests/emulated runs it: deliver, read, write
  // (7 RPDOs + SYNC), deliver, the nodes react. `state` (if any) is what the plant holds
  // at this SYNC; `record` (if any) receives what the nodes sent in the previous cycle.
  bool live_cycle(const State* state, CycleFrames* record) {
    now_ += kCycleNs;
    (void)bus_.deliver(now_);
    // The peer received only the nodes' frames since the last discard().
    std::array<can::Frame, 64> buf{};
    const std::size_t n = peer_->poll(buf);
    if (record != nullptr) {
      record->count = 0;
      for (std::size_t i = 0; i < n; ++i) {
        if (from_master(buf[i])) continue;
        if (record->count == record->frame.size()) return false;
        record->frame[record->count++] = buf[i];
      }
    }
    if (jd_.read(now_, fb_) != hal::Status::kOk) return false;
    if (jd_.write(now_, std::array<double, hal::kJointCount>{}) != hal::Status::kOk) return false;
    (void)bus_.deliver(now_ + kCycleNs / 4);
    discard(*peer_);  // the master's RPDOs and SYNC
    if (state != nullptr) {
      for (std::size_t j = 0; j < hal::kJointCount; ++j) {
        plant_.q[j] = state->q(static_cast<Eigen::Index>(j));
        plant_.qd[j] = state->qd(static_cast<Eigen::Index>(j));
      }
      for (std::size_t a = 0; a < 3; ++a) force_.force[a] = state->f(static_cast<Eigen::Index>(a));
    }
    rack_->step(now_ + kCycleNs / 4);
    return true;
  }
  bool live_until(hal::DrivesState s, int max_cycles) {
    for (int i = 0; i < max_cycles && jd_.state() != s; ++i) {
      if (!live_cycle(nullptr, nullptr)) return false;
    }
    return jd_.state() == s;
  }

  can::InprocBus bus_;
  can::InprocPort* master_{nullptr};
  can::InprocPort* nodes_port_{nullptr};
  can::InprocPort* peer_{nullptr};
  em::HoldPlant plant_;
  em::ConstantForce force_;
  std::vector<std::unique_ptr<em::EmulatedDrive>> drives_;
  std::unique_ptr<em::EmulatedForceSensor> sensor_;
  std::unique_ptr<em::NodeRack> rack_;
  hal::JointDrives jd_;
  hal::JointFeedback fb_{};
  std::uint64_t now_{0};
  std::vector<CycleFrames> frames_;
};

// The controller input of a replayed cycle: the decoded joint feedback; the tip force of
// the recorded state (the facade decodes the drives only, the sensor's TPDOs reach the
// controller by another path not benchmarked here).
inline fw::Input controller_input(const hal::JointFeedback& fb, const State& s) noexcept {
  fw::Input in;
  for (std::size_t j = 0; j < hal::kJointCount; ++j) {
    in.q(static_cast<Eigen::Index>(j)) = fb.q[j];
    in.qd(static_cast<Eigen::Index>(j)) = fb.qd[j];
  }
  in.f_tip = s.f;
  in.dt = s.dt;
  return in;
}

inline std::array<double, hal::kJointCount> torque_array(const mdl::Vec7& tau) noexcept {
  std::array<double, hal::kJointCount> t{};
  for (std::size_t j = 0; j < hal::kJointCount; ++j) t[j] = tau(static_cast<Eigen::Index>(j));
  return t;
}

}  // namespace lwrctl::bench::hal_cycle
