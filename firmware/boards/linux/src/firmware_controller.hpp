#pragma once
// The firmware's Controller<Stack> behind the board's loop (board::CycleController). On a
// board there is no scenario: the controller is configured at the first feedback with
// every drive enabled, its targets holding where the arm is (the tasks' points and the
// tool orientation from the nominal model at the measured q, the null-space target q
// itself, zero contact force on force tasks), the gains of the given Config (the
// firmware's default_config() unless a configuration file says otherwise).
#include <memory>
#include <string>

#include "controller_file.hpp"
#include "lwrctl/board/loop.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::board {

using Vec7 = model::Vec7;

template <class Stack>
class FirmwareController final : public CycleController {
 public:
  FirmwareController(const model::Params& mp, const firmware::Config<Stack>& base)
      : mp_(mp), ctrl_(std::make_unique<firmware::Controller<Stack>>(mp)), cfg_(base) {}

  // targets: the controller file's fixed targets, applied over the hold targets.
  FirmwareController(const model::Params& mp, const firmware::Config<Stack>& base,
                     std::vector<typename ControllerFile<Stack>::Setting> targets)
      : FirmwareController(mp, base) {
    targets_ = std::move(targets);
  }

  [[nodiscard]] bool start(const hal::JointFeedback& fb, double dt, std::string& why) override {
    namespace fw = firmware;
    const Vec7 q = vec7(fb.q), qd = vec7(fb.qd);
    hold_targets<Stack>(mp_, q, cfg_);
    for (const auto& t : targets_) t.second(cfg_);
    cfg_.nominal_dt = dt;
    if (const fw::Status st = ctrl_->configure(cfg_); st != fw::Status::kOk) {
      why = std::string("the controller refuses its configuration: ") + fw::status_name(st);
      return false;
    }
    const model::Vec3 f(fb.tip_force[0], fb.tip_force[1], fb.tip_force[2]);
    if (const fw::Status st = ctrl_->start(q, qd, f); st != fw::Status::kOk) {
      why =
          std::string("the controller refuses to start at the measured q: ") + fw::status_name(st);
      return false;
    }
    return true;
  }

  [[nodiscard]] const CycleReply& cycle(const hal::JointFeedback& fb, double dt) override {
    firmware::Input in{vec7(fb.q), vec7(fb.qd),
                       model::Vec3(fb.tip_force[0], fb.tip_force[1], fb.tip_force[2]), dt};
    in.joints_fresh = fb.fresh;
    in.force_fresh = fb.force_fresh;
    const firmware::Output<Stack>& out = ctrl_->step(in);
    for (std::size_t j = 0; j < hal::kJointCount; ++j)
      r_.tau[j] = out.tau[static_cast<Eigen::Index>(j)];
    r_.mode = static_cast<int>(out.mode);
    r_.fault = out.mode == firmware::Mode::kFault;
    return r_;
  }

 private:
  static Vec7 vec7(const std::array<double, hal::kJointCount>& a) {
    Vec7 v;
    for (std::size_t j = 0; j < hal::kJointCount; ++j) v[static_cast<Eigen::Index>(j)] = a[j];
    return v;
  }
  model::Params mp_;
  std::unique_ptr<firmware::Controller<Stack>> ctrl_;
  firmware::Config<Stack> cfg_;
  std::vector<typename ControllerFile<Stack>::Setting> targets_;
  CycleReply r_{};
};

}  // namespace lwrctl::board
