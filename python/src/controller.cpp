// lwrctl.controller: the paper's three stacks (firmware/paper_cases.hpp) with their
// configuration as Python objects of the C++ names. configure(), start(), set_targets()
// and set_null_space_target() run the C++ checks; a refused call raises StatusError with
// the status' C++ name and the configuration fields that cause it (found by the C++
// checks themselves: each field changed from default_config() is put back in turn, and
// the fields whose reset changes the status are named; see culprit_fields()).
#include "lwrctl/firmware/controller.hpp"

#include <array>
#include <string>
#include <vector>

#include "common.hpp"
#include "lwrctl/firmware/config_fields.hpp"
#include "lwrctl/firmware/paper_cases.hpp"

namespace lwrctl::python {

model::Params params_from_file(const std::string& path);  // model.cpp

namespace {

namespace fw = lwrctl::firmware;
using fw::Status;
using model::Mat3;
using model::Vec3;
using model::Vec7;

const char* status_cpp_name(Status s) {
  switch (s) {
    case Status::kOk:
      return "kOk";
    case Status::kNotConfigured:
      return "kNotConfigured";
    case Status::kInvalidGain:
      return "kInvalidGain";
    case Status::kInvalidTarget:
      return "kInvalidTarget";
    case Status::kInvalidPartition:
      return "kInvalidPartition";
    case Status::kInvalidInput:
      return "kInvalidInput";
    case Status::kSingularStart:
      return "kSingularStart";
    case Status::kGainOutOfRange:
      return "kGainOutOfRange";
    case Status::kTargetOutOfRange:
      return "kTargetOutOfRange";
    case Status::kObserverUnstable:
      return "kObserverUnstable";
    case Status::kInvalidSafetyLimit:
      return "kInvalidSafetyLimit";
  }
  return "unknown";
}

const char* mode_name(fw::Mode m) {
  switch (m) {
    case fw::Mode::kNotStarted:
      return "kNotStarted";
    case fw::Mode::kTasks:
      return "kTasks";
    case fw::Mode::kToImpedance:
      return "kToImpedance";
    case fw::Mode::kImpedance:
      return "kImpedance";
    case fw::Mode::kToTasks:
      return "kToTasks";
    case fw::Mode::kSafeHold:
      return "kSafeHold";
    case fw::Mode::kHoldTorque:
      return "kHoldTorque";
    case fw::Mode::kFault:
      return "kFault";
    case fw::Mode::kCollisionReaction:
      return "kCollisionReaction";
  }
  return "unknown";
}

struct FlagName {
  fw::Flag flag;
  const char* name;
};
constexpr std::array<FlagName, 19> kFlagNames = {{
    {fw::Flag::kNotStarted, "kNotStarted"},
    {fw::Flag::kInputNonFinite, "kInputNonFinite"},
    {fw::Flag::kInputOutOfRange, "kInputOutOfRange"},
    {fw::Flag::kTorqueSaturated, "kTorqueSaturated"},
    {fw::Flag::kJointLimit, "kJointLimit"},
    {fw::Flag::kVelocityLimit, "kVelocityLimit"},
    {fw::Flag::kSingular, "kSingular"},
    {fw::Flag::kBasisSvd, "kBasisSvd"},
    {fw::Flag::kExternalTorqueHigh, "kExternalTorqueHigh"},
    {fw::Flag::kFallback, "kFallback"},
    {fw::Flag::kForceIntegralClamped, "kForceIntegralClamped"},
    {fw::Flag::kObserverCompensationOff, "kObserverCompensationOff"},
    {fw::Flag::kVelocityGlitch, "kVelocityGlitch"},
    {fw::Flag::kVelocityInconsistent, "kVelocityInconsistent"},
    {fw::Flag::kStaleData, "kStaleData"},
    {fw::Flag::kFaultLatched, "kFaultLatched"},
    {fw::Flag::kContact, "kContact"},
    {fw::Flag::kCollision, "kCollision"},
    {fw::Flag::kPositionGlitch, "kPositionGlitch"},
}};

const char* contact_class_name(fw::ContactClass c) {
  switch (c) {
    case fw::ContactClass::kNone:
      return "kNone";
    case fw::ContactClass::kContact:
      return "kContact";
    case fw::ContactClass::kCollision:
      return "kCollision";
  }
  return "unknown";
}

// lwrctl.controller.StatusError (a ValueError); a leaked reference, so that nothing is
// released after the interpreter has finalized.
PyObject* g_status_error = nullptr;

[[noreturn]] void raise_status(const char* call, Status s, const std::vector<std::string>& fields) {
  std::string msg = std::string(call) + ": " + status_cpp_name(s) + " (" + fw::status_name(s) + ")";
  if (!fields.empty()) {
    msg += " in ";
    for (std::size_t i = 0; i < fields.size(); ++i) msg += (i ? ", " : "") + fields[i];
  }
  // No field is at fault: the controller holds no configuration yet.
  if (s == Status::kNotConfigured) msg += ": call configure() first";
  py::object e = py::handle(g_status_error)(msg);
  e.attr("status") = status_cpp_name(s);
  e.attr("description") = fw::status_name(s);
  e.attr("call") = call;
  e.attr("fields") = py::cast(fields);
  PyErr_SetObject(g_status_error, e.ptr());
  throw py::error_already_set();
}

// Every leaf field of a Config with its C++ path (firmware/config_fields.hpp, the list the
// board's controller file reads too): f(path, field of a, same field of b).
template <class Stack, class F>
void visit_fields(fw::Config<Stack>& a, const fw::Config<Stack>& b, F&& f) {
  fw::visit_config_fields(
      a, b,
      [&](const char* section, int task, const char* key, auto& field, const auto& default_value) {
        const std::string path = task >= 0  ? "tasks[" + std::to_string(task) + "]." + key
                                 : *section ? std::string(section) + "." + key
                                            : std::string(key);
        f(path, field, default_value);
      });
}

// The status of `cfg` with the fields marked in `reset` (by visit order) put back to
// default_config(), as the C++ checks of a scratch controller see it.
template <class Stack>
Status status_with_reset(fw::Controller<Stack>& scratch, const fw::Config<Stack>& cfg,
                         const fw::Config<Stack>& def, const std::vector<bool>& reset) {
  fw::Config<Stack> probe = cfg;
  std::size_t i = 0;
  visit_fields(probe, def, [&](const std::string&, auto& field, const auto& default_value) {
    if (reset[i++]) field = default_value;
  });
  return scratch.configure(probe);
}

// The fields responsible for the refused status `s` (the C++ checks decide; a scratch
// controller runs them). First the fields whose reset to default_config() alone changes
// the status. If there is none (the same fault in two fields: either one still refuses),
// a culprit set: fields are reset cumulatively until the status changes, the field that
// changed it is kept reset and the scan starts again, until the status is no longer `s`;
// then every kept field whose reset is not needed (the status stays changed without it)
// is dropped. The set is empty only if default_config() itself is refused.
template <class Stack>
std::vector<std::string> culprit_fields(const model::Params& params, const fw::Config<Stack>& cfg,
                                        Status s) {
  fw::Controller<Stack> scratch(params);
  const fw::Config<Stack> def = fw::default_config<Stack>();
  fw::Config<Stack> probe = cfg;
  std::vector<std::string> names;
  visit_fields(probe, def,
               [&](const std::string& name, auto&, const auto&) { names.push_back(name); });
  const std::size_t n = names.size();
  std::vector<std::string> fields;
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<bool> only(n, false);
    only[i] = true;
    if (status_with_reset(scratch, cfg, def, only) != s) fields.push_back(names[i]);
  }
  if (!fields.empty()) return fields;

  std::vector<bool> kept(n, false);
  while (status_with_reset(scratch, cfg, def, kept) == s) {
    std::vector<bool> reset = kept;
    std::size_t changed = n;
    for (std::size_t i = 0; i < n && changed == n; ++i) {
      if (kept[i]) continue;
      reset[i] = true;
      if (status_with_reset(scratch, cfg, def, reset) != s) changed = i;
    }
    if (changed == n) break;  // every field reset and still `s`: default_config() is refused
    kept[changed] = true;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!kept[i]) continue;
    kept[i] = false;
    if (status_with_reset(scratch, cfg, def, kept) == s) kept[i] = true;  // needed
  }
  for (std::size_t i = 0; i < n; ++i)
    if (kept[i]) fields.push_back(names[i]);
  return fields;
}

// numpy-valued property of a fixed-size Eigen member.
template <class Cls, int R, int C>
void vec_property(Cls& cls, const char* name, Eigen::Matrix<double, R, C> Cls::type::*member,
                  const char* doc) {
  using T = typename Cls::type;
  cls.def_property(
      name, [member](const T& s) { return to_numpy(s.*member); },
      [member, name](T& s, py::handle v) { s.*member = to_eigen<R, C>(v, name); }, doc);
}

void bind_config_parts(py::module_& m) {
  py::enum_<fw::ObserverDiscretization>(m, "ObserverDiscretization")
      .value("kEuler", fw::ObserverDiscretization::kEuler)
      .value("kTrapezoid", fw::ObserverDiscretization::kTrapezoid);
  py::enum_<fw::ObserverTorqueTiming>(m, "ObserverTorqueTiming")
      .value("kHeld", fw::ObserverTorqueTiming::kHeld)
      .value("kAlgorithm1", fw::ObserverTorqueTiming::kAlgorithm1);
  py::enum_<fw::ContactForce>(m, "ContactForce")
      .value("kOff", fw::ContactForce::kOff)
      .value("kForceTaskAxes", fw::ContactForce::kForceTaskAxes)
      .value("kFullVector", fw::ContactForce::kFullVector);
  py::enum_<fw::CollisionReaction>(m, "CollisionReaction")
      .value("kContinue", fw::CollisionReaction::kContinue)
      .value("kReflex", fw::CollisionReaction::kReflex)
      .value("kStop", fw::CollisionReaction::kStop);

  py::class_<fw::TaskGains> gains(
      m, "TaskGains",
      "Gains of one task: position eq. 24 / orientation eq. 25 (kp, kd per base axis), "
      "force eq. 23 (kf_p, kf_i, kf_d, force_integral_limit).");
  gains.def(py::init<>());
  vec_property(gains, "kp", &fw::TaskGains::kp, "[1/s^2] per base axis (eq. 24, 25)");
  vec_property(gains, "kd", &fw::TaskGains::kd, "[1/s] per base axis (eq. 24, 25)");
  gains.def_readwrite("kf_p", &fw::TaskGains::kf_p, "[(m/s^2)/N] eq. 23")
      .def_readwrite("kf_i", &fw::TaskGains::kf_i, "[(m/s^2)/(N s)] eq. 23")
      .def_readwrite("kf_d", &fw::TaskGains::kf_d, "[1/s] eq. 23")
      .def_readwrite("force_integral_limit", &fw::TaskGains::force_integral_limit,
                     "[N s] anti-windup");

  py::class_<fw::TaskTarget> target(m, "TaskTarget", "Set point of one task (regulation).");
  target.def(py::init<>());
  vec_property(target, "x_d", &fw::TaskTarget::x_d, "position task: desired point position [m]");
  vec_property(target, "xd_d", &fw::TaskTarget::xd_d, "position task: desired velocity [m/s]");
  vec_property(target, "xdd_d", &fw::TaskTarget::xdd_d,
               "position task: desired acceleration [m/s^2]");
  vec_property(target, "R_d", &fw::TaskTarget::R_d,
               "orientation task: desired tool rotation (3, 3), base frame");
  target.def_readwrite("f_d", &fw::TaskTarget::f_d,
                       "force task: desired force the robot applies [N]");

  py::class_<fw::TaskConfig>(m, "TaskConfig")
      .def(py::init<>())
      .def_readwrite("gains", &fw::TaskConfig::gains)
      .def_readwrite("target", &fw::TaskConfig::target);

  py::class_<fw::NullSpaceConfig> ns(m, "NullSpaceConfig",
                                     "Null-space compliance, eq. 26 (joint-space gains).");
  ns.def(py::init<>());
  vec_property(ns, "q_d", &fw::NullSpaceConfig::q_d, "desired joint configuration [rad]");
  vec_property(ns, "stiffness", &fw::NullSpaceConfig::stiffness, "K_r,p diagonal [N m/rad]");
  vec_property(ns, "damping", &fw::NullSpaceConfig::damping, "D diagonal [N m s/rad]");

  py::class_<fw::ObserverConfig> obs(m, "ObserverConfig", "Generalized-momentum observer, eq. 21.");
  obs.def(py::init<>());
  vec_property(obs, "gain", &fw::ObserverConfig::gain, "K_obs diagonal [1/s]");
  obs.def_readwrite("discretization", &fw::ObserverConfig::discretization)
      .def_readwrite("torque_timing", &fw::ObserverConfig::torque_timing)
      .def_readwrite(
          "compensation", &fw::ObserverConfig::compensation,
          "observer compensation in eq. 23-25 (False: the paper's runs without observer)");

  using Basis = fw::BasisConfig<2>;
  py::class_<Basis>(m, "BasisConfig",
                    "Null-space basis, eq. 8 (Ott's column sets, bit j = joint j+1).")
      .def(py::init<>())
      .def_property(
          "ott_columns",
          [](const Basis& b) {
            return std::vector<int>(b.ott_columns.begin(), b.ott_columns.end());
          },
          [](Basis& b, const std::vector<int>& v) {
            if (v.size() != b.ott_columns.size())
              throw py::value_error("ott_columns: expected 2 entries");
            for (std::size_t i = 0; i < v.size(); ++i) {
              if (v[i] < 0 || v[i] > 255)
                throw py::value_error("ott_columns: entries are 8-bit masks");
              b.ott_columns[i] = static_cast<std::uint8_t>(v[i]);
            }
          })
      .def_readwrite("svd_rcond", &Basis::svd_rcond);

  py::class_<fw::DlsConfig>(m, "DlsConfig", "Damped least squares (Remark 4).")
      .def(py::init<>())
      .def_readwrite("threshold", &fw::DlsConfig::threshold)
      .def_readwrite("max_damping", &fw::DlsConfig::max_damping);

  py::class_<fw::FallbackConfig> fb(m, "FallbackConfig",
                                    "Section 5.4 fallback to joint impedance.");
  fb.def(py::init<>())
      .def_readwrite("enabled", &fw::FallbackConfig::enabled)
      .def_readwrite("exit_fraction", &fw::FallbackConfig::exit_fraction)
      .def_readwrite("hold_time", &fw::FallbackConfig::hold_time)
      .def_readwrite("blend_in_time", &fw::FallbackConfig::blend_in_time)
      .def_readwrite("blend_out_time", &fw::FallbackConfig::blend_out_time);
  vec_property(fb, "tau_ext_limit", &fw::FallbackConfig::tau_ext_limit, "[N m]");
  vec_property(fb, "stiffness", &fw::FallbackConfig::stiffness, "[N m/rad]");
  vec_property(fb, "damping", &fw::FallbackConfig::damping, "[N m s/rad]");

  py::class_<fw::SafetyConfig>(m, "SafetyConfig", "Input guard and monitoring limits.")
      .def(py::init<>())
      .def_readwrite("torque_scale", &fw::SafetyConfig::torque_scale)
      .def_readwrite("joint_limit_margin", &fw::SafetyConfig::joint_limit_margin)
      .def_readwrite("q_invalid_margin", &fw::SafetyConfig::q_invalid_margin)
      .def_readwrite("qd_invalid_factor", &fw::SafetyConfig::qd_invalid_factor)
      .def_readwrite("f_max", &fw::SafetyConfig::f_max)
      .def_readwrite("dt_max", &fw::SafetyConfig::dt_max)
      .def_readwrite("brake_time", &fw::SafetyConfig::brake_time)
      .def_readwrite("stale_hold_cycles", &fw::SafetyConfig::stale_hold_cycles)
      .def_readwrite("stale_fault_cycles", &fw::SafetyConfig::stale_fault_cycles);

  py::class_<fw::SensorModel> sens(
      m, "SensorModel",
      "The stated sensor model of the plausibility check (firmware/sensing.hpp).");
  sens.def(py::init<>())
      .def_readwrite("plausibility", &fw::SensorModel::plausibility)
      .def_readwrite("encoder_counts_per_rev", &fw::SensorModel::encoder_counts_per_rev)
      .def_readwrite("q_noise", &fw::SensorModel::q_noise)
      .def_readwrite("qd_noise", &fw::SensorModel::qd_noise)
      .def_readwrite("gate_sigmas", &fw::SensorModel::gate_sigmas)
      .def_readwrite("prediction_delay_cycles", &fw::SensorModel::prediction_delay_cycles)
      .def_readwrite("bias_time", &fw::SensorModel::bias_time)
      .def_readwrite("max_replaced_cycles", &fw::SensorModel::max_replaced_cycles)
      .def_readwrite("tare_force_at_start", &fw::SensorModel::tare_force_at_start)
      .def_readwrite("force_bias_limit", &fw::SensorModel::force_bias_limit)
      .def_readwrite("estimator", &fw::SensorModel::estimator,
                     "the per-joint velocity estimator (sensing.hpp); off: the checked values")
      .def_readwrite("estimator_process_scale", &fw::SensorModel::estimator_process_scale,
                     "scale of its process noise (0.01-100)")
      .def_readwrite("estimator_position", &fw::SensorModel::estimator_position,
                     "the filtered q replaces the checked q too");
  vec_property(sens, "unmodelled_torque", &fw::SensorModel::unmodelled_torque, "[N m]");

  py::class_<fw::LoopDesign>(
      m, "LoopDesign",
      "Gain shaping of the joint-space loops (config.hpp); shaping = False is eq. 26 as printed.")
      .def(py::init<>())
      .def_readwrite("shaping", &fw::LoopDesign::shaping)
      .def_readwrite("damping_bound", &fw::LoopDesign::damping_bound)
      .def_readwrite("stiffness_bound", &fw::LoopDesign::stiffness_bound)
      .def_static("for_margin_and_delay", &fw::LoopDesign::for_margin_and_delay,
                  py::arg("inertia_margin"), py::arg("delay_cycles"));

  py::class_<fw::CollisionConfig> col(
      m, "CollisionConfig", "Collision pipeline (firmware/collision.hpp, docs/collisions.md).");
  col.def(py::init<>())
      .def_readwrite("enabled", &fw::CollisionConfig::enabled)
      .def_readwrite("inertia_error", &fw::CollisionConfig::inertia_error)
      .def_readwrite("startup_blanking", &fw::CollisionConfig::startup_blanking)
      .def_readwrite("release_fraction", &fw::CollisionConfig::release_fraction)
      .def_readwrite("isolation_fraction", &fw::CollisionConfig::isolation_fraction)
      .def_readwrite("detection_gain", &fw::CollisionConfig::detection_gain)
      .def_readwrite("impact_corner", &fw::CollisionConfig::impact_corner)
      .def_readwrite("reaction", &fw::CollisionConfig::reaction)
      .def_readwrite("reflex_time", &fw::CollisionConfig::reflex_time)
      .def_readwrite("stop_deceleration", &fw::CollisionConfig::stop_deceleration)
      .def_readwrite("isolation_tie_fraction", &fw::CollisionConfig::isolation_tie_fraction)
      .def_readwrite("isolation_tie_level", &fw::CollisionConfig::isolation_tie_level)
      .def_readwrite("isolation_stations_per_cycle",
                     &fw::CollisionConfig::isolation_stations_per_cycle)
      .def_readwrite("friction_coefficient", &fw::CollisionConfig::friction_coefficient)
      .def_readwrite("isolation_tool_sensor", &fw::CollisionConfig::isolation_tool_sensor)
      .def_readwrite("tool_sensor_fraction", &fw::CollisionConfig::tool_sensor_fraction)
      .def_readwrite("isolation_prefer_seen_joint",
                     &fw::CollisionConfig::isolation_prefer_seen_joint)
      .def_readwrite("isolation_junction_distance",
                     &fw::CollisionConfig::isolation_junction_distance);
  vec_property(col, "lower", &fw::CollisionConfig::lower, "contact level on |r_det| [N m]");
  vec_property(col, "upper", &fw::CollisionConfig::upper, "collision level on |r_det| [N m]");
  vec_property(col, "impact", &fw::CollisionConfig::impact, "impact level on |r_hp| [N m]");
  vec_property(col, "speed_margin", &fw::CollisionConfig::speed_margin, "[N m s/rad]");
  vec_property(col, "isolation_level", &fw::CollisionConfig::isolation_level, "[N m]");
  vec_property(col, "reflex_gain", &fw::CollisionConfig::reflex_gain, "K_R");
  vec_property(col, "hold_stiffness", &fw::CollisionConfig::hold_stiffness, "[N m/rad]");
  vec_property(col, "hold_damping", &fw::CollisionConfig::hold_damping, "[N m s/rad]");

  py::class_<fw::CollisionReport> rep(m, "CollisionReport",
                                      "Output.collision (firmware/collision.hpp).");
  rep.def_property_readonly(
         "contact_class",
         [](const fw::CollisionReport& r) { return contact_class_name(r.contact_class); })
      .def_readonly("impact", &fw::CollisionReport::impact)
      .def_readonly("reacting", &fw::CollisionReport::reacting)
      .def_readonly("link", &fw::CollisionReport::link)
      .def_readonly("ambiguous_link", &fw::CollisionReport::ambiguous_link)
      .def_readonly("fitted", &fw::CollisionReport::fitted)
      .def_readonly("fit_age", &fw::CollisionReport::fit_age)
      .def_readonly("fit_residual", &fw::CollisionReport::fit_residual)
      .def_readonly("time_since_detection", &fw::CollisionReport::time_since_detection)
      .def_property_readonly("force",
                             [](const fw::CollisionReport& r) { return to_numpy(r.force); })
      .def_property_readonly("point",
                             [](const fw::CollisionReport& r) { return to_numpy(r.point); })
      .def_property_readonly("torque",
                             [](const fw::CollisionReport& r) { return to_numpy(r.torque); })
      .def_property_readonly("residual",
                             [](const fw::CollisionReport& r) { return to_numpy(r.residual); })
      .def_property_readonly(
          "impact_residual",
          [](const fw::CollisionReport& r) { return to_numpy(r.impact_residual); })
      .def_property_readonly("lower_level",
                             [](const fw::CollisionReport& r) { return to_numpy(r.lower_level); })
      .def_property_readonly("upper_level",
                             [](const fw::CollisionReport& r) { return to_numpy(r.upper_level); })
      .def_property_readonly("impact_level",
                             [](const fw::CollisionReport& r) { return to_numpy(r.impact_level); });
}

template <std::size_t N>
py::array_t<double> stack3(const std::array<Vec3, N>& v) {
  py::array_t<double> a(std::vector<py::ssize_t>{static_cast<py::ssize_t>(N), 3});
  for (std::size_t i = 0; i < N; ++i) store(v[i], a.mutable_data() + 3 * i);
  return a;
}

const char* kind_name(fw::TaskKind k) {
  switch (k) {
    case fw::TaskKind::kPosition:
      return "position";
    case fw::TaskKind::kForce:
      return "force";
    case fw::TaskKind::kOrientation:
      return "orientation";
  }
  return "unknown";
}

template <class Stack>
void bind_stack(py::module_& m, const char* name, const char* doc) {
  using Ctrl = fw::Controller<Stack>;
  using Cfg = fw::Config<Stack>;
  using Out = fw::Output<Stack>;
  constexpr std::size_t kTasks = static_cast<std::size_t>(Stack::kNumTasks);

  py::class_<Ctrl> cls(m, name, doc);

  py::class_<Cfg>(cls, "Config", "Config<Stack> of firmware/config.hpp (C++ field names).")
      .def(py::init([] { return fw::default_config<Stack>(); }), "default_config<Stack>()")
      .def_property_readonly(
          "tasks",
          [](py::object self) {
            Cfg& c = self.cast<Cfg&>();
            py::list l;
            for (auto& t : c.tasks)
              l.append(py::cast(&t, py::return_value_policy::reference_internal, self));
            return l;
          },
          "per flat task index (the stack's task order, see the class' `tasks`)")
      .def_readwrite("null_space", &Cfg::null_space)
      .def_readwrite("observer", &Cfg::observer)
      .def_readwrite("basis", &Cfg::basis)
      .def_readwrite("dls", &Cfg::dls)
      .def_readwrite("fallback", &Cfg::fallback)
      .def_readwrite("safety", &Cfg::safety)
      .def_readwrite("collision", &Cfg::collision)
      .def_readwrite("sensing", &Cfg::sensing)
      .def_readwrite("loop", &Cfg::loop)
      .def_readwrite("contact_force", &Cfg::contact_force)
      .def_readwrite("nominal_dt", &Cfg::nominal_dt)
      .def("copy", [](const Cfg& c) { return Cfg(c); });

  py::class_<Out>(cls, "Output", "Output<Stack> of one step() (firmware/controller.hpp), copied.")
      .def_property_readonly(
          "tau", [](const Out& o) { return to_numpy(o.tau); }, "saturated torque [N m] (eq. 19)")
      .def_property_readonly("tau_command", [](const Out& o) { return to_numpy(o.tau_command); })
      .def_property_readonly(
          "residual", [](const Out& o) { return to_numpy(o.residual); },
          "observer residual r_k (eq. 21)")
      .def_property_readonly("tau_ext_estimate",
                             [](const Out& o) { return to_numpy(o.tau_ext_estimate); })
      .def_property_readonly(
          "task_error", [](const Out& o) { return stack3(o.task_error); },
          "(num_tasks, 3): position x_d - x, orientation eps_de, force [0] = f_d - f_f")
      .def_property_readonly("task_velocity", [](const Out& o) { return stack3(o.task_velocity); })
      .def_readonly("force_error", &Out::force_error)
      .def_readonly("force_integral", &Out::force_integral)
      .def_property_readonly(
          "null_space_error", [](const Out& o) { return to_numpy(o.null_space_error); },
          "q_d - q (eq. 26)")
      .def_property_readonly("singularity_measure",
                             [](const Out& o) {
                               return std::vector<double>(o.singularity_measure.begin(),
                                                          o.singularity_measure.end());
                             })
      .def_property_readonly("basis",
                             [](const Out& o) {
                               std::vector<std::string> b;
                               for (auto x : o.basis)
                                 b.emplace_back(x == fw::BasisMethod::kOtt ? "kOtt" : "kSvd");
                               return b;
                             })
      .def_readonly("fallback_blend", &Out::fallback_blend)
      .def_readonly("null_space_gain_scale", &Out::null_space_gain_scale)
      .def_property_readonly("joint_gain_scale",
                             [](const Out& o) { return to_numpy(o.joint_gain_scale); })
      .def_readonly("collision", &Out::collision)
      .def_property_readonly(
          "mode", [](const Out& o) { return mode_name(o.mode); }, "Mode, C++ name")
      .def_property_readonly("status_bits", [](const Out& o) { return o.status.bits; })
      .def_property_readonly(
          "status_flags",
          [](const Out& o) {
            std::vector<std::string> names;
            for (const auto& f : kFlagNames)
              if (o.status.has(f.flag)) names.emplace_back(f.name);
            return names;
          },
          "names of the Flag bits set this cycle")
      .def_property_readonly("saturated_joints",
                             [](const Out& o) { return o.status.saturated_joints; })
      .def_property_readonly("limit_joints", [](const Out& o) { return o.status.limit_joints; })
      .def_property_readonly("velocity_joints",
                             [](const Out& o) { return o.status.velocity_joints; })
      .def_property_readonly("stale_joints", [](const Out& o) { return o.status.stale_joints; })
      .def_property_readonly("q_glitch_joints",
                             [](const Out& o) { return o.status.q_glitch_joints; })
      .def_property_readonly("qd_glitch_joints",
                             [](const Out& o) { return o.status.qd_glitch_joints; });

  py::list tasks;
  for (const auto& t : Stack::kTables.tasks) {
    py::dict d;
    d["kind"] = kind_name(t.kind);
    d["point"] = t.point == fw::TaskPoint::kToolTip ? "tool_tip" : "wrist";
    d["axes"] =
        std::string(t.axes & 1 ? "x" : "") + (t.axes & 2 ? "y" : "") + (t.axes & 4 ? "z" : "");
    d["level"] = t.level + 1;
    tasks.append(d);
  }
  cls.attr("tasks") = tasks;
  cls.attr("num_tasks") = Stack::kNumTasks;
  cls.attr("main_levels") = Stack::kMainLevels;

  cls.def(py::init([](py::object params_file) {
            return new Ctrl(params_file.is_none()
                                ? model::nominal_params()
                                : params_from_file(params_file.cast<std::string>()));
          }),
          py::arg("params_file") = py::none(),
          "A controller with the nominal model parameters (or limits, tool tip and gravity from a "
          "parameter file).")
      .def_static("default_config", [] { return fw::default_config<Stack>(); })
      .def(
          "configure",
          [](Ctrl& c, const Cfg& cfg) {
            const Status s = c.configure(cfg);
            if (s != Status::kOk)
              raise_status("configure", s, culprit_fields<Stack>(c.params(), cfg, s));
          },
          py::arg("config"),
          "Validates (the C++ ranges, config.hpp limits) and stores the configuration.")
      .def(
          "start",
          [](Ctrl& c, py::handle q0, py::handle qd0, py::handle f0) {
            const Vec7 q = to_eigen<7, 1>(q0, "q0");
            const Vec7 qd = qd0.is_none() ? Vec7::Zero() : to_eigen<7, 1>(qd0, "qd0");
            const Vec3 f = f0.is_none() ? Vec3::Zero() : to_eigen<3, 1>(f0, "f0");
            const Status s = c.start(q, qd, f);
            if (s != Status::kOk) raise_status("start", s, {});
          },
          py::arg("q0"), py::arg("qd0") = py::none(), py::arg("f0") = py::none(),
          "Arms the controller: observer p(0) = M(q0) qd0, r(0) = 0 (eq. 21).")
      .def(
          "step",
          [](Ctrl& c, py::handle q, py::handle qd, py::handle f_tip, double dt, int joints_fresh,
             bool force_fresh) {
            fw::Input in;
            in.q = to_eigen<7, 1>(q, "q");
            in.qd = to_eigen<7, 1>(qd, "qd");
            in.f_tip = f_tip.is_none() ? Vec3::Zero() : to_eigen<3, 1>(f_tip, "f_tip");
            in.dt = dt;
            if (joints_fresh < 0 || joints_fresh > 0x7F)
              throw py::value_error("joints_fresh: a 7-bit mask");
            in.joints_fresh = static_cast<std::uint8_t>(joints_fresh);
            in.force_fresh = force_fresh;
            return Out(c.step(in));
          },
          py::arg("q"), py::arg("qd"), py::arg("f_tip") = py::none(), py::arg("dt") = 1e-3,
          py::arg("joints_fresh") = 0x7F, py::arg("force_fresh") = true,
          "One control cycle (torque law eq. 19, observer eq. 21); returns a copy of the Output.")
      .def(
          "set_targets",
          [](Ctrl& c, const std::vector<fw::TaskTarget>& targets) {
            if (targets.size() != kTasks)
              throw py::value_error("targets: expected " + std::to_string(kTasks) + " TaskTarget");
            std::array<fw::TaskTarget, kTasks> t{};
            for (std::size_t i = 0; i < kTasks; ++i) t[i] = targets[i];
            const Status s = c.set_targets(t);
            if (s == Status::kNotConfigured) raise_status("set_targets", s, {});
            if (s != Status::kOk) {
              std::vector<std::string> fields;
              for (std::size_t i = 0; i < kTasks; ++i) {
                Cfg probe = c.config();
                probe.tasks[i].target = targets[i];
                fw::Controller<Stack> scratch(c.params());
                if (scratch.configure(probe) != Status::kOk)
                  fields.push_back("targets[" + std::to_string(i) + "]");
              }
              raise_status("set_targets", s, fields);
            }
          },
          py::arg("targets"))
      .def(
          "set_null_space_target",
          [](Ctrl& c, py::handle q_d) {
            const Status s = c.set_null_space_target(to_eigen<7, 1>(q_d, "q_d"));
            if (s != Status::kOk)
              raise_status("set_null_space_target", s,
                           s == Status::kNotConfigured
                               ? std::vector<std::string>{}
                               : std::vector<std::string>{"null_space.q_d"});
          },
          py::arg("q_d"))
      .def("clear_fault", &Ctrl::clear_fault)
      .def("clear_collision", &Ctrl::clear_collision)
      .def_property_readonly("fault_latched", &Ctrl::fault_latched)
      .def_property_readonly("started", &Ctrl::started)
      .def_property_readonly(
          "config", [](const Ctrl& c) { return Cfg(c.config()); },
          "a copy of the stored configuration");
}

}  // namespace

void bind_controller(py::module_& m) {
  g_status_error =
      py::exception<std::runtime_error>(m, "StatusError", PyExc_ValueError).release().ptr();
  m.attr("StatusError").attr("__doc__") =
      "A call refused by the C++ checks: .status (C++ Status name), .description, .call, .fields";
  bind_config_parts(m);
  bind_stack<fw::CaseI>(
      m, "CaseI",
      "Case I (section 5): level 1 force z + position x, y of the tool tip; level 2 wrist x, y; "
      "level 3 null-space compliance (eq. 26).");
  bind_stack<fw::CaseII>(
      m, "CaseII",
      "Case II: level 1 tool orientation (eq. 25) + wrist x, y; level 2 tool tip z; level 3 "
      "compliance.");
  bind_stack<fw::CaseIII>(
      m, "CaseIII", "Case III: level 1 tool tip x, y, z; level 2 wrist x, y; level 3 compliance.");
  py::dict limits;
  limits["kMaxPoleTimesDt"] = fw::limits::kMaxPoleTimesDt;
  limits["kMaxDampingTimesDt"] = fw::limits::kMaxDampingTimesDt;
  limits["kMaxTargetDistance"] = fw::limits::kMaxTargetDistance;
  limits["kMaxEulerGainTimesDt"] = fw::limits::kMaxEulerGainTimesDt;
  limits["kMaxTrapezoidGainTimesDt"] = fw::limits::kMaxTrapezoidGainTimesDt;
  limits["kMaxDt"] = fw::limits::kMaxDt;
  limits["kMaxForce"] = fw::limits::kMaxForce;
  limits["kMinDampingPerStiffness"] = fw::limits::kMinDampingPerStiffness;
  m.attr("limits") = limits;
}

}  // namespace lwrctl::python
