#pragma once
// The seam between the emulated nodes and a plant (the Bullet plant plugs in here
// later). Joint indices 0..6; SI units (rad, rad/s, N m, N).
#include <array>

namespace lwrctl::emulated {

class JointPlantIo {
 public:
  virtual ~JointPlantIo() = default;
  [[nodiscard]] virtual double position(int joint) const = 0;  // rad, link side
  [[nodiscard]] virtual double velocity(int joint) const = 0;  // rad/s, link side
  // The joint torque the drive measures (torque actual); a plant without a torque
  // sensor model returns the torque it is applying.
  [[nodiscard]] virtual double torque(int joint) const = 0;
  // Called by the drive at every SYNC with the torque it applies until the next SYNC
  // (0 outside operation enabled / mode 10 and on every fault).
  virtual void set_torque(int joint, double torque_nm) = 0;
};

class TipForceSource {
 public:
  virtual ~TipForceSource() = default;
  // Force at the tool tip, N, in the sensor frame (here: base frame, eq. 40's f_f sign).
  [[nodiscard]] virtual std::array<double, 3> tip_force() const = 0;
};

// A plant that holds what it is given: positions / velocities set by the test, torque
// actual = the applied torque. Records the torque applied at each SYNC.
class HoldPlant final : public JointPlantIo {
 public:
  std::array<double, 7> q{}, qd{}, applied{};
  std::array<unsigned, 7> set_calls{};
  [[nodiscard]] double position(int j) const override { return q[static_cast<unsigned>(j)]; }
  [[nodiscard]] double velocity(int j) const override { return qd[static_cast<unsigned>(j)]; }
  [[nodiscard]] double torque(int j) const override { return applied[static_cast<unsigned>(j)]; }
  void set_torque(int j, double t) override {
    applied[static_cast<unsigned>(j)] = t;
    ++set_calls[static_cast<unsigned>(j)];
  }
};

class ConstantForce final : public TipForceSource {
 public:
  std::array<double, 3> force{};
  [[nodiscard]] std::array<double, 3> tip_force() const override { return force; }
};

}  // namespace lwrctl::emulated
