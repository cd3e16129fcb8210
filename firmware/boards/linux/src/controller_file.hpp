#pragma once
// The controller file of the board program (issue 20 item 2; docs/boards.md "Controller
// file"): which stack, dt, and the values of the firmware's Config that differ from
// default_config(): task gains (and fixed targets), null space, observer, fallback,
// safety, sensing (sensor model), loop design, collision. The reader checks types and
// names only; the ranges are the firmware's own configure(): the file is configured once
// at load time (targets held at the ready pose), before any bus is opened, and when
// configure() refuses, every setting is tried alone on the defaults to name the key(s)
// at fault. ConfigError "<file>: key '<key>': ..." (exit 3).
#include <algorithm>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "lwrctl/board/config_file.hpp"
#include "lwrctl/firmware/controller.hpp"
#include "lwrctl/model/lwr4.hpp"

namespace lwrctl::board {

template <class Stack>
struct ControllerFile {
  using Cfg = firmware::Config<Stack>;
  using Setting = std::pair<std::string, std::function<void(Cfg&)>>;
  std::vector<Setting> gains;    // applied to default_config() once
  std::vector<Setting> targets;  // applied after the hold targets, at every start
  double dt = 1e-3;
  [[nodiscard]] Cfg base() const {
    Cfg c = firmware::default_config<Stack>();
    for (const Setting& s : gains) s.second(c);
    return c;
  }
};

// The hold targets at joint positions q (FirmwareController::start uses the same).
template <class Stack>
void hold_targets(const model::Params& mp, const model::Vec7& q, firmware::Config<Stack>& cfg) {
  namespace fw = firmware;
  model::Workspace ws{};
  model::update_kinematics(mp, ws, q);
  const auto& tool = ws.frame[model::index(model::Frame::kTool)];
  const auto& wrist = ws.frame[model::index(model::Frame::kWrist)];
  for (std::size_t i = 0; i < static_cast<std::size_t>(Stack::kNumTasks); ++i) {
    const fw::TaskSpec& spec = Stack::kTables.tasks[i];
    fw::TaskConfig& tc = cfg.tasks[i];
    if (spec.kind == fw::TaskKind::kForce) {
      tc.target.f_d = 0.0;
    } else if (spec.kind == fw::TaskKind::kOrientation) {
      tc.target.R_d = tool.R;
    } else {
      tc.target.x_d = spec.point == fw::TaskPoint::kWrist ? wrist.p : tool.p;
    }
  }
  cfg.null_space.q_d = q;
}

// The stack named in the file ("case1", "case2", "case3"; default case1).
inline std::string controller_file_stack(const std::string& file, const nlohmann::json& j) {
  if (!j.contains("stack")) return "case1";
  return JsonAt{file}.one_of(j["stack"], "stack", {"case1", "case2", "case3"});
}

template <class Stack>
ControllerFile<Stack> load_controller_file(const std::string& file, const nlohmann::json& j) {
  namespace fw = firmware;
  using Cfg = fw::Config<Stack>;
  const JsonAt at{file};
  ControllerFile<Stack> out;
  at.only_keys(j, "",
               {"stack", "dt", "tasks", "null_space", "observer", "fallback", "safety", "sensing",
                "loop", "collision"});
  auto add = [&](std::vector<typename ControllerFile<Stack>::Setting>& to, std::string key,
                 std::function<void(Cfg&)> f) { to.emplace_back(std::move(key), std::move(f)); };
  if (j.contains("dt")) out.dt = at.number_in(j["dt"], "dt", 1e-4, 0.1, "s");

  if (j.contains("tasks")) {
    const nlohmann::json& t = j["tasks"];
    const auto n = static_cast<std::size_t>(Stack::kNumTasks);
    if (!t.is_array() || t.size() != n)
      config_fail(file, "tasks",
                  "expected an array of " + std::to_string(n) + " tasks for this stack");
    for (std::size_t i = 0; i < n; ++i) {
      const std::string k = "tasks[" + std::to_string(i) + "]";
      const nlohmann::json& o = at.object(t[i], k);
      const fw::TaskSpec spec = Stack::kTables.tasks[i];
      if (spec.kind == fw::TaskKind::kForce) {
        at.only_keys(o, k + ".", {"kf_p", "kf_i", "kf_d", "integral_limit", "f_d"});
        if (o.contains("kf_p"))
          add(out.gains, k + ".kf_p",
              [i, v = at.number(o["kf_p"], k + ".kf_p")](Cfg& c) { c.tasks[i].gains.kf_p = v; });
        if (o.contains("kf_i"))
          add(out.gains, k + ".kf_i",
              [i, v = at.number(o["kf_i"], k + ".kf_i")](Cfg& c) { c.tasks[i].gains.kf_i = v; });
        if (o.contains("kf_d"))
          add(out.gains, k + ".kf_d",
              [i, v = at.number(o["kf_d"], k + ".kf_d")](Cfg& c) { c.tasks[i].gains.kf_d = v; });
        if (o.contains("integral_limit"))
          add(out.gains, k + ".integral_limit",
              [i, v = at.number(o["integral_limit"], k + ".integral_limit")](Cfg& c) {
                c.tasks[i].gains.force_integral_limit = v;
              });
        if (o.contains("f_d"))
          add(out.targets, k + ".f_d",
              [i, v = at.number(o["f_d"], k + ".f_d")](Cfg& c) { c.tasks[i].target.f_d = v; });
      } else {
        if (spec.kind == fw::TaskKind::kOrientation) {
          at.only_keys(o, k + ".", {"kp", "kd"});
        } else {
          at.only_keys(o, k + ".", {"kp", "kd", "x_d"});
        }
        if (o.contains("kp"))
          add(out.gains, k + ".kp",
              [i, v = at.vec<3>(o["kp"], k + ".kp", true)](Cfg& c) { c.tasks[i].gains.kp = v; });
        if (o.contains("kd"))
          add(out.gains, k + ".kd",
              [i, v = at.vec<3>(o["kd"], k + ".kd", true)](Cfg& c) { c.tasks[i].gains.kd = v; });
        if (o.contains("x_d"))
          add(out.targets, k + ".x_d", [i, v = at.vec<3>(o["x_d"], k + ".x_d", false)](Cfg& c) {
            c.tasks[i].target.x_d = v;
          });
      }
    }
  }
  auto section = [&](const char* name,
                     std::initializer_list<const char*> keys) -> const nlohmann::json* {
    if (!j.contains(name)) return nullptr;
    const nlohmann::json& s = at.object(j[name], name);
    at.only_keys(s, std::string(name) + ".", keys);
    return &s;
  };
  // A Vec7 field (one number for all joints allowed), a number, a bool, a whole number.
#define LWRCTL_V7(sec, key, field)              \
  if (sec->contains(key))                       \
    add(out.gains, std::string(name) + "." key, \
        [v = at.vec<7>((*sec)[key], std::string(name) + "." key, true)](Cfg& c) { c.field = v; });
#define LWRCTL_NUM(sec, key, field)             \
  if (sec->contains(key))                       \
    add(out.gains, std::string(name) + "." key, \
        [v = at.number((*sec)[key], std::string(name) + "." key)](Cfg& c) { c.field = v; });
#define LWRCTL_BOOL(sec, key, field)            \
  if (sec->contains(key))                       \
    add(out.gains, std::string(name) + "." key, \
        [v = at.boolean((*sec)[key], std::string(name) + "." key)](Cfg& c) { c.field = v; });
#define LWRCTL_INT(sec, key, field)                                                             \
  if (sec->contains(key))                                                                       \
    add(out.gains, std::string(name) + "." key,                                                 \
        [v = static_cast<int>(at.integer_in((*sec)[key], std::string(name) + "." key, -1000000, \
                                            1000000))](Cfg& c) { c.field = v; });
  {
    const char* name = "null_space";
    if (const nlohmann::json* s = section(name, {"stiffness", "damping", "q_d"})) {
      LWRCTL_V7(s, "stiffness", null_space.stiffness)
      LWRCTL_V7(s, "damping", null_space.damping)
      if (s->contains("q_d"))
        add(out.targets, "null_space.q_d",
            [v = at.vec<7>((*s)["q_d"], "null_space.q_d", false)](Cfg& c) {
              c.null_space.q_d = v;
            });
    }
  }
  {
    const char* name = "observer";
    if (const nlohmann::json* s = section(name, {"gain", "discretization", "compensation"})) {
      LWRCTL_V7(s, "gain", observer.gain)
      LWRCTL_BOOL(s, "compensation", observer.compensation)
      if (s->contains("discretization")) {
        const bool euler = at.one_of((*s)["discretization"], "observer.discretization",
                                     {"trapezoid", "euler"}) == "euler";
        add(out.gains, "observer.discretization", [euler](Cfg& c) {
          c.observer.discretization =
              euler ? fw::ObserverDiscretization::kEuler : fw::ObserverDiscretization::kTrapezoid;
        });
      }
    }
  }
  {
    const char* name = "fallback";
    if (const nlohmann::json* s =
            section(name, {"enabled", "tau_ext_limit", "exit_fraction", "hold_time",
                           "blend_in_time", "blend_out_time", "stiffness", "damping"})) {
      LWRCTL_BOOL(s, "enabled", fallback.enabled)
      LWRCTL_V7(s, "tau_ext_limit", fallback.tau_ext_limit)
      LWRCTL_NUM(s, "exit_fraction", fallback.exit_fraction)
      LWRCTL_NUM(s, "hold_time", fallback.hold_time)
      LWRCTL_NUM(s, "blend_in_time", fallback.blend_in_time)
      LWRCTL_NUM(s, "blend_out_time", fallback.blend_out_time)
      LWRCTL_V7(s, "stiffness", fallback.stiffness)
      LWRCTL_V7(s, "damping", fallback.damping)
    }
  }
  {
    const char* name = "safety";
    if (const nlohmann::json* s = section(
            name, {"torque_scale", "joint_limit_margin", "q_invalid_margin", "qd_invalid_factor",
                   "f_max", "dt_max", "brake_time", "stale_hold_cycles", "stale_fault_cycles"})) {
      LWRCTL_NUM(s, "torque_scale", safety.torque_scale)
      LWRCTL_NUM(s, "joint_limit_margin", safety.joint_limit_margin)
      LWRCTL_NUM(s, "q_invalid_margin", safety.q_invalid_margin)
      LWRCTL_NUM(s, "qd_invalid_factor", safety.qd_invalid_factor)
      LWRCTL_NUM(s, "f_max", safety.f_max)
      LWRCTL_NUM(s, "dt_max", safety.dt_max)
      LWRCTL_NUM(s, "brake_time", safety.brake_time)
      LWRCTL_INT(s, "stale_hold_cycles", safety.stale_hold_cycles)
      LWRCTL_INT(s, "stale_fault_cycles", safety.stale_fault_cycles)
    }
  }
  {
    const char* name = "sensing";
    if (const nlohmann::json* s =
            section(name, {"plausibility", "encoder_counts_per_rev", "q_noise", "qd_noise",
                           "gate_sigmas", "tare_force_at_start", "force_bias_limit"})) {
      LWRCTL_BOOL(s, "plausibility", sensing.plausibility)
      LWRCTL_NUM(s, "encoder_counts_per_rev", sensing.encoder_counts_per_rev)
      LWRCTL_NUM(s, "q_noise", sensing.q_noise)
      LWRCTL_NUM(s, "qd_noise", sensing.qd_noise)
      LWRCTL_NUM(s, "gate_sigmas", sensing.gate_sigmas)
      LWRCTL_BOOL(s, "tare_force_at_start", sensing.tare_force_at_start)
      LWRCTL_NUM(s, "force_bias_limit", sensing.force_bias_limit)
    }
  }
  {
    const char* name = "loop";
    if (const nlohmann::json* s = section(name, {"inertia_margin", "delay_cycles", "shaping"})) {
      // LoopDesign::for_margin_and_delay (config.hpp): out-of-range inputs give a design
      // configure() refuses.
      if (s->contains("inertia_margin") || s->contains("delay_cycles")) {
        const double margin = s->contains("inertia_margin")
                                  ? at.number((*s)["inertia_margin"], "loop.inertia_margin")
                                  : fw::limits::kInertiaMargin;
        const int delay = s->contains("delay_cycles")
                              ? static_cast<int>(at.integer_in((*s)["delay_cycles"],
                                                               "loop.delay_cycles", -1000, 1000))
                              : fw::limits::kDesignDelayCycles;
        const std::string key = !s->contains("delay_cycles") ? "loop.inertia_margin"
                                : !s->contains("inertia_margin")
                                    ? "loop.delay_cycles"
                                    : "loop.inertia_margin', 'loop.delay_cycles";  // one design
        add(out.gains, key, [margin, delay](Cfg& c) {
          const bool shaping = c.loop.shaping;
          c.loop = fw::LoopDesign::for_margin_and_delay(margin, delay);
          c.loop.shaping = shaping;
        });
      }
      LWRCTL_BOOL(s, "shaping", loop.shaping)
    }
  }
  {
    const char* name = "collision";
    if (const nlohmann::json* s =
            section(name, {"enabled", "reaction", "lower", "upper", "detection_gain", "reflex_time",
                           "stop_deceleration"})) {
      LWRCTL_BOOL(s, "enabled", collision.enabled)
      LWRCTL_V7(s, "lower", collision.lower)
      LWRCTL_V7(s, "upper", collision.upper)
      LWRCTL_NUM(s, "detection_gain", collision.detection_gain)
      LWRCTL_NUM(s, "reflex_time", collision.reflex_time)
      LWRCTL_NUM(s, "stop_deceleration", collision.stop_deceleration)
      if (s->contains("reaction")) {
        const std::string r =
            at.one_of((*s)["reaction"], "collision.reaction", {"reflex", "stop", "continue"});
        add(out.gains, "collision.reaction", [r](Cfg& c) {
          c.collision.reaction = r == "continue" ? fw::CollisionReaction::kContinue
                                 : r == "stop"   ? fw::CollisionReaction::kStop
                                                 : fw::CollisionReaction::kReflex;
        });
      }
    }
  }
#undef LWRCTL_V7
#undef LWRCTL_NUM
#undef LWRCTL_BOOL
#undef LWRCTL_INT

  // The ranges: the firmware's configure() at the ready pose, before any bus is opened.
  const model::Params mp = model::nominal_params();
  auto verdict = [&](const std::vector<const typename ControllerFile<Stack>::Setting*>& only) {
    Cfg c = fw::default_config<Stack>();
    c.nominal_dt = out.dt;
    for (const auto* s : only)
      if (std::find_if(out.gains.begin(), out.gains.end(),
                       [&](const auto& g) { return &g == s; }) != out.gains.end())
        s->second(c);
    hold_targets<Stack>(mp, fw::ready_pose(), c);
    for (const auto* s : only)
      if (std::find_if(out.targets.begin(), out.targets.end(),
                       [&](const auto& g) { return &g == s; }) != out.targets.end())
        s->second(c);
    auto ctrl = std::make_unique<fw::Controller<Stack>>(mp);
    return ctrl->configure(c);
  };
  std::vector<const typename ControllerFile<Stack>::Setting*> all;
  for (const auto& s : out.gains) all.push_back(&s);
  for (const auto& s : out.targets) all.push_back(&s);
  if (const fw::Status st = verdict(all); st != fw::Status::kOk) {
    // The defaults at the file's dt first: then dt is at fault, not the values.
    if (const fw::Status st0 = verdict({}); st0 != fw::Status::kOk)
      config_fail(file, "dt",
                  std::string("the firmware's configure() refuses its defaults at dt = ") +
                      std::to_string(out.dt) + " s: " + fw::status_name(st0));
    std::string keys;
    for (const auto* s : all) {
      if (verdict({s}) != fw::Status::kOk) keys += (keys.empty() ? "" : "', '") + s->first;
    }
    if (keys.empty()) {
      // Each value passes alone: their combination (e.g. dt with a gain) is refused.
      for (const auto* s : all) keys += (keys.empty() ? "" : "', '") + s->first;
      if (keys.empty()) keys = "dt";
      config_fail(
          file, keys,
          std::string("the firmware's configure() refuses the combination of these values: ") +
              fw::status_name(st) + " (dt = " + std::to_string(out.dt) + " s)");
    }
    config_fail(file, keys,
                std::string("the firmware's configure() refuses it: ") + fw::status_name(st) +
                    " (dt = " + std::to_string(out.dt) +
                    " s; docs/controller.md gives the ranges)");
  }
  return out;
}

}  // namespace lwrctl::board
