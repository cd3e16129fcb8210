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
#include <array>
#include <cstring>
#include <functional>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "lwrctl/board/config_file.hpp"
#include "lwrctl/firmware/config_fields.hpp"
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

// A Config field read from the file by its type (firmware/config_fields.hpp names it):
// true/false, a number, a whole number, 7 numbers (or one for all), a name of an
// enumeration, an array of whole numbers 0-255 (basis.ott_columns: bit j = joint j+1).
// collision.shapes (the arm's geometry, from the model file) has no file form.
namespace controller_file_detail {
template <class E>
struct EnumNames {
  static constexpr std::array<const char*, 0> kNames{};
};
// In enumerator order (config.hpp, collision.hpp).
template <>
struct EnumNames<firmware::ObserverDiscretization> {
  static constexpr std::array kNames{"euler", "trapezoid"};
};
template <>
struct EnumNames<firmware::ObserverTorqueTiming> {
  static constexpr std::array kNames{"held", "algorithm1"};
};
template <>
struct EnumNames<firmware::ContactForce> {
  static constexpr std::array kNames{"off", "force_task_axes", "full_vector"};
};
template <>
struct EnumNames<firmware::CollisionReaction> {
  static constexpr std::array kNames{"continue", "reflex", "stop"};
};
template <class T>
struct IsByteArray : std::false_type {};
template <std::size_t N>
struct IsByteArray<std::array<std::uint8_t, N>> : std::true_type {};

template <class T>
constexpr bool kReadable =
    std::is_same_v<T, bool> || std::is_same_v<T, double> || std::is_same_v<T, int> ||
    std::is_same_v<T, firmware::Vec7> ||
    (std::is_enum_v<T> && EnumNames<T>::kNames.size() > 0) || IsByteArray<T>::value;

template <class T>
T read_field(const JsonAt& at, const nlohmann::json& v, const std::string& key) {
  if constexpr (std::is_same_v<T, bool>) {
    return at.boolean(v, key);
  } else if constexpr (std::is_same_v<T, double>) {
    return at.number(v, key);
  } else if constexpr (std::is_same_v<T, int>) {
    return static_cast<int>(at.integer_in(v, key, -1000000, 1000000));
  } else if constexpr (std::is_same_v<T, firmware::Vec7>) {
    return at.vec<7>(v, key, true);
  } else if constexpr (std::is_enum_v<T>) {
    const auto& names = EnumNames<T>::kNames;
    if (v.is_string())
      for (std::size_t i = 0; i < names.size(); ++i)
        if (v.get<std::string>() == names[i]) return static_cast<T>(i);
    std::string list;
    for (const char* n : names) list += (list.empty() ? "" : ", ") + std::string(n);
    config_fail(at.file, key, "expected one of: " + list);
  } else {
    T out{};
    if (!v.is_array() || v.size() != out.size())
      config_fail(at.file, key,
                  "expected an array of " + std::to_string(out.size()) + " whole numbers 0-255");
    for (std::size_t i = 0; i < out.size(); ++i)
      out[i] = static_cast<std::uint8_t>(
          at.integer_in(v[i], key + "[" + std::to_string(i) + "]", 0, 255));
    return out;
  }
}

// The keys of a section that the file can set (visit_config_fields' order).
template <class Stack>
std::vector<const char*> section_keys(const char* section) {
  std::vector<const char*> keys;
  firmware::Config<Stack> c = firmware::default_config<Stack>();
  firmware::visit_config_fields(
      c, c, [&](const char* s, int task, const char* k, auto& field, const auto&) {
        using T = std::decay_t<decltype(field)>;
        if constexpr (kReadable<T>)
          if (task < 0 && std::strcmp(s, section) == 0) keys.push_back(k);
      });
  return keys;
}

// Sets the field section.key of c to v (types match by construction: v was read as it).
template <class Stack, class V>
void set_field(firmware::Config<Stack>& c, const char* section, const char* key, const V& v) {
  firmware::visit_config_fields(
      c, c, [&](const char* s, int task, const char* k, auto& field, const auto&) {
        if constexpr (std::is_same_v<std::decay_t<decltype(field)>, V>)
          if (task < 0 && std::strcmp(s, section) == 0 && std::strcmp(k, key) == 0) field = v;
      });
}
}  // namespace controller_file_detail

template <class Stack>
ControllerFile<Stack> load_controller_file(const std::string& file, const nlohmann::json& j) {
  namespace fw = firmware;
  using Cfg = fw::Config<Stack>;
  const JsonAt at{file};
  ControllerFile<Stack> out;
  at.only_keys(j, "",
               {"stack", "dt", "tasks", "null_space", "observer", "basis", "dls", "fallback",
                "safety", "sensing", "loop", "collision", "contact_force"});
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
  // The sections: every field of the Config's section that has a file form, by its C++
  // name (firmware/config_fields.hpp; the same names the Python bindings give). Besides
  // them, loop takes inertia_margin and delay_cycles (LoopDesign::for_margin_and_delay,
  // applied before loop's own fields, so that explicit bounds win).
  namespace cfd = controller_file_detail;
  for (const char* name : {"null_space", "observer", "basis", "dls", "fallback", "safety",
                           "sensing", "loop", "collision"}) {
    if (!j.contains(name)) continue;
    const nlohmann::json& s = at.object(j[name], name);
    const bool loop = std::strcmp(name, "loop") == 0;
    const bool collision = std::strcmp(name, "collision") == 0;
    std::vector<const char*> keys = cfd::section_keys<Stack>(name);
    if (loop) keys.insert(keys.begin(), {"inertia_margin", "delay_cycles"});
    if (collision)
      keys.insert(keys.begin(), {"noise_levels", "noise_at_pose", "derived_window_levels"});
    for (auto it = s.begin(); it != s.end(); ++it) {
      if (std::none_of(keys.begin(), keys.end(), [&](const char* k) { return it.key() == k; })) {
        std::string list;
        for (const char* k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
        config_fail(file, std::string(name) + "." + it.key(),
                    "unknown key (expected one of: " + list + ")");
      }
    }
    if (loop) {
      // LoopDesign::for_margin_and_delay (config.hpp): out-of-range inputs give a design
      // configure() refuses.
      if (s.contains("inertia_margin") || s.contains("delay_cycles")) {
        const double margin = s.contains("inertia_margin")
                                  ? at.number(s["inertia_margin"], "loop.inertia_margin")
                                  : fw::limits::kInertiaMargin;
        const int delay = s.contains("delay_cycles")
                              ? static_cast<int>(at.integer_in(s["delay_cycles"],
                                                               "loop.delay_cycles", -1000, 1000))
                              : fw::limits::kDesignDelayCycles;
        const std::string key = !s.contains("delay_cycles") ? "loop.inertia_margin"
                                : !s.contains("inertia_margin")
                                    ? "loop.delay_cycles"
                                    : "loop.inertia_margin', 'loop.delay_cycles";  // one design
        add(out.gains, key, [margin, delay](Cfg& c) {
          const bool shaping = c.loop.shaping;
          c.loop = fw::LoopDesign::for_margin_and_delay(margin, delay);
          c.loop.shaping = shaping;
        });
      }
    }
    if (collision && s.contains("noise_at_pose") && !s.contains("noise_levels"))
      config_fail(file, "collision.noise_at_pose", "needs \"noise_levels\": true");
    if (collision && s.contains("noise_levels") &&
        at.boolean(s["noise_levels"], "collision.noise_levels")) {
      // The levels' noise terms derived from the file's sensor model (firmware
      // set_noise_levels(), as the simulation does): at every start, after the hold targets
      // and the file's own values, because the velocity estimator's filter is that of the
      // inertia at the null-space target, the arm's pose at the start. The file's explicit
      // residual_noise, impact_noise, noise_sigmas and noise_row_bound are replaced.
      const bool at_pose =
          !s.contains("noise_at_pose") || at.boolean(s["noise_at_pose"], "collision.noise_at_pose");
      add(out.targets, "collision.noise_levels",
          [at_pose, dt = out.dt, bound = fw::inertia_row_bound(model::nominal_params())](Cfg& c) {
            (void)fw::set_noise_levels(
                c.collision, c.sensing,
                c.observer.discretization == fw::ObserverDiscretization::kEuler,
                model::nominal_params(), bound, c.null_space.q_d, dt, at_pose);
          });
    }
    if (collision && s.contains("derived_window_levels") &&
        at.boolean(s["derived_window_levels"], "collision.derived_window_levels")) {
      // The velocity-window test's model term from the stated model uncertainty and the
      // file's sensor model (firmware set_velocity_window_levels(), as the simulation does),
      // at every start over the file's velocity_window_torque, _friction, _margin and
      // _stop_speed; nothing with the window off.
      add(out.targets, "collision.derived_window_levels", [dt = out.dt](Cfg& c) {
        (void)fw::set_velocity_window_levels(
            c.collision, c.observer.gain,
            c.observer.discretization == fw::ObserverDiscretization::kEuler, c.sensing, dt);
      });
    }
    Cfg probe = fw::default_config<Stack>();
    fw::visit_config_fields(
        probe, probe, [&](const char* sec, int task, const char* k, auto& field, const auto&) {
          using T = std::decay_t<decltype(field)>;
          if constexpr (cfd::kReadable<T>) {
            if (task >= 0 || std::strcmp(sec, name) != 0 || !s.contains(k)) return;
            const std::string key = std::string(name) + "." + k;
            if constexpr (std::is_same_v<T, fw::Vec7>) {
              if (key == "null_space.q_d") {  // a target: over the hold targets, at every start
                add(out.targets, key,
                    [v = at.vec<7>(s[k], key, false)](Cfg& c) { c.null_space.q_d = v; });
                return;
              }
            }
            add(out.gains, key, [name, k, v = cfd::read_field<T>(at, s[k], key)](Cfg& c) {
              cfd::set_field<Stack>(c, name, k, v);
            });
          }
        });
  }
  if (j.contains("contact_force"))
    add(out.gains, "contact_force",
        [v = cfd::read_field<fw::ContactForce>(at, j["contact_force"], "contact_force")](Cfg& c) {
          c.contact_force = v;
        });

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
