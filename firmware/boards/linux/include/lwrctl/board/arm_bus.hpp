#pragma once
// The arm's CANopen network as the controller sees it: the drives' data (encoder, gear,
// rated torque), the bus layout and the facade's configuration built from them, the
// messages of a facade error and the end of a run on the bus. The board program
// (lwrctl-board), lwrctl-ctrl and the simulation's plant side (sim_host/src/bus/arm_bus.hpp:
// the emulated nodes built from the same data) all take it from here, so both ends of a
// two-process run agree on scaling and layout without either peeking into the other.
// Linux program code (not embedded): the parse functions throw std::invalid_argument.
#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <string>

#include "lwrctl/hal/joint_drives.hpp"
#include "lwrctl/model/types.hpp"

namespace lwrctl::board {

using Vec7 = model::Vec7;

// The drives of the arm (docs/hal.md "Drive object dictionary"), per joint: 0x608F encoder
// increments per motor revolution, 0x6091 gear ratio (motor revolutions per shaft
// revolution: sub 1, with sub 2 = 1), 0x6076 rated torque = the joint's torque limit of
// the robot file (so 0x6072 = 1000 per mille clamps there). These defaults are the
// committed bus file's (firmware/boards/linux/config/bus_two_fd.json) but for the rated
// torque; a bus file gives its own (BusFile::arm).
struct ArmDrives {
  std::array<std::uint32_t, hal::kJointCount> encoder_increments{16384, 16384, 16384, 16384,
                                                                 16384, 16384, 16384};
  std::array<std::uint32_t, hal::kJointCount> gear_ratio{160, 160, 160, 160, 160, 160, 160};
  Vec7 rated_torque = Vec7::Constant(176.0);  // N m
};

// "two-fd" (default: joints 1-4 on bus 0, 5-7 and the sensor on bus 1, FD + BRS),
// "one-fd", "one-classic". std::invalid_argument for another name.
struct BusLayout {
  int buses = 2;
  hal::cia301::PdoFormat pdo_format = hal::cia301::PdoFormat::kFdBrs;
};
BusLayout parse_bus_layout(const std::string& name);

// "fine" (0x2071, 0.1 mN m) or "per-mille" (0x6071); std::invalid_argument otherwise.
hal::TorqueObject parse_torque_object(const std::string& name);

// Position (0x6064) and velocity (0x606C, increments/s) units per rad of joint j.
double increments_per_rad(const ArmDrives& d, std::size_t j);
// 0x6076 of joint j in mN m.
std::uint32_t rated_torque_mnm(const ArmDrives& d, std::size_t j);

// The facade's configuration: layout, scaling, cycle, torque object (node-IDs and buses
// the facade's defaults: joint j is node j + 1, the sensor node 8).
hal::JointDrivesConfig facade_config(const ArmDrives& d, const BusLayout& layout, double dt,
                                     hal::TorqueObject torque_object);

// What a facade in kError reports, as plain data (for the message and its tests).
struct FacadeError {
  hal::DrivesError error{hal::DrivesError::kNone};
  std::size_t slot{0};  // joint index, or hal::kSensorSlot
  std::uint8_t node{0};
  std::uint16_t last_emcy{0};
  std::uint32_t abort_code{0};
  hal::ConfigFailure step{};  // the configuration step that failed (SDO / wrong device)
};
// The node is the one the facade was configured with (jd.config()).
FacadeError facade_error(const hal::JointDrives& jd);

// The message of a facade error, naming the joint (or the sensor) and its node, e.g.
// "drive fault, joint 4 (node 4, last EMCY 0x4310)";
// "SDO abort, joint 6 (node 6): write of 0x1A00:02 = 0x60640020 refused with 0x06040041
//  (Object cannot be mapped to the PDO)";
// "wrong device type, joint 7 (node 7): 0x1000:00 read 0x00000194, expected 0x0192 in
//  the bits 0x0000FFFF".
std::string describe_facade_error(const FacadeError& e);
std::string describe_facade_error(const hal::JointDrives& jd);

// The end of a run on the bus (after the last cycle, a signal or an error):
// JointDrives::deactivate() walks every drive to switch on disabled with these
// controlwords, one per cycle as the drive's statusword confirms each step (CiA 402-2
// transitions 5 disable operation, 6 shutdown, 7 disable voltage; the facade's
// next_controlword), zero torque in every RPDO; then NMT stop (broadcast) on every port.
// No quick stop: the controller ends its run in a held state, and transition 5 runs the
// drive's disable operation option (0x605C), its controlled stop (docs/vcan.md).
inline constexpr std::array<std::uint16_t, 3> kEndOfRunControlwords = {0x0007, 0x0006, 0x0000};
// Runs that sequence from bus time now_ns: next_cycle() waits for the next period and
// returns the bus time; at most max_cycles cycles. True when every drive reported switch
// on disabled.
bool end_run_on_bus(hal::JointDrives& jd, std::span<hal::can::Port* const> ports,
                    std::uint64_t now_ns, const std::function<std::uint64_t()>& next_cycle,
                    int max_cycles = 500);

}  // namespace lwrctl::board
