#include "runs/setup.hpp"

#include "lwrctl/sim/canopen_transport.hpp"
#ifdef LWRCTL_HAVE_SOCKETCAN
#include "bus/socketcan_plant.hpp"
#include "lwrctl/board/config_file.hpp"
#include "lwrctl/emulated/drive.hpp"
#include "lwrctl/emulated/ft_sensor.hpp"
#include "lwrctl/emulated/plant_io.hpp"
#include "lwrctl/hal/can/inproc_bus.hpp"
#endif

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "bus/arm_bus.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "report/output.hpp"

namespace lwrctl::sim {

namespace fw = lwrctl::firmware;

Vec7 inertia_row_bound() {
  static const Vec7 bound = fw::inertia_row_bound(model::nominal_params());
  return bound;
}

fw::SensorModel stated_sensor_model(const Scenario& sc) {
  fw::SensorModel m{};
  m.plausibility = sc.sensing.plausibility;  // sensing.hpp (issue 18)
  m.encoder_counts_per_rev = sc.sensing.encoder_counts_per_rev;
  m.q_noise = sc.sensing.q_noise;
  m.qd_noise = sc.sensing.qd_noise;
  m.tare_force_at_start = sc.sensing.tare_force_at_start;
  m.estimator = sc.sensing.estimator;
  m.estimator_process_scale = sc.sensing.estimator_process_scale;
  m.estimator_position = sc.sensing.estimator_position;
  return m;
}

fw::DetectionLevels scenario_noise_levels(const Scenario& sc, fw::CollisionConfig& cc,
                                          const Vec7& q_d, double dt) {
  return fw::set_noise_levels(cc, stated_sensor_model(sc), sc.discretization == "euler",
                              model::nominal_params(), inertia_row_bound(), q_d, dt,
                              sc.collision.noise_at_pose);
}

namespace {

// The limit checks blame the scenario's field, or --duration when it overrides.
[[noreturn]] void limit_fail(const Scenario& sc, const RunOptions& ro, const std::string& field,
                             const std::string& what) {
  if (ro.duration)
    throw std::invalid_argument(ro.names.duration + " " + num_text(*ro.duration) + " s: " + what);
  scenario_fail(sc, field, what);
}

// A gain against the controller's discrete-time bound (firmware config.hpp, limits):
// named here with the range, rather than configure()'s kGainOutOfRange afterwards.
void check_gain(const Scenario& sc, const std::string& field, double v, double hi,
                const std::string& unit, const std::string& why) {
  if (v >= 0 && v <= hi) return;
  std::ostringstream m;
  m << num_text(v) << ' ' << unit << " is outside the accepted range [0, " << num_text(hi) << "] "
    << unit << " (" << why << ')';
  scenario_fail(sc, field, m.str());
}

void check_task_gains(const Scenario& sc, std::size_t i, fw::TaskKind kind, const TaskScenario& t,
                      double dt, double f_max) {
  namespace lim = fw::limits;
  const std::string w = "tasks[" + std::to_string(i) + "].";
  if (kind == fw::TaskKind::kForce) {
    check_gain(sc, w + "kf_p", t.kf_p, lim::kMaxTaskAcceleration / f_max, "(m/s^2)/N",
               "kf_p f_max <= " + num_text(lim::kMaxTaskAcceleration) +
                   " m/s^2 at f_max = " + num_text(f_max) + " N");
    check_gain(sc, w + "kf_d", t.kf_d, lim::kMaxDampingTimesDt / dt, "1/s",
               "kf_d dt <= " + num_text(lim::kMaxDampingTimesDt));
    check_gain(sc, w + "integral_limit", t.integral_limit, 10.0 * f_max, "N s", "at most 10 f_max");
    if (t.integral_limit > 0)
      check_gain(sc, w + "kf_i", t.kf_i, lim::kMaxTaskAcceleration / t.integral_limit,
                 "(m/s^2)/(N s)",
                 "kf_i integral_limit <= " + num_text(lim::kMaxTaskAcceleration) + " m/s^2");
    return;
  }
  const double kp_max = (lim::kMaxPoleTimesDt / dt) * (lim::kMaxPoleTimesDt / dt);
  for (int c = 0; c < 3; ++c) {
    std::string ci = "[";
    ci += std::to_string(c);
    ci += "]";
    check_gain(sc, w + "kp" + ci, t.kp[c], kp_max, "1/s^2",
               "sqrt(kp) dt <= " + num_text(lim::kMaxPoleTimesDt));
    check_gain(sc, w + "kd" + ci, t.kd[c], lim::kMaxDampingTimesDt / dt, "1/s",
               "kd dt <= " + num_text(lim::kMaxDampingTimesDt));
  }
}

// The joint-space gains of one section against the firmware's own check (configure():
// ranges, and damping >= kMinDampingPerStiffness dt stiffness, which the firmware's
// defaults meet only up to a dt of 1-2 ms): ScenarioError naming the joint and the rule.
void check_joint_gains(const Scenario& sc, const std::string& stiffness_field,
                       const std::string& damping_field, const Vec7& stiffness, const Vec7& damping,
                       double dt) {
  if (fw::detail::joint_gains_check(stiffness, damping, dt) == fw::Status::kOk) return;
  for (int j = 0; j < 7; ++j) {
    Vec7 k = Vec7::Zero(), d = Vec7::Zero();  // zero gains pass: joint j alone
    k(j) = stiffness(j);
    d(j) = damping(j);
    if (fw::detail::joint_gains_check(k, d, dt) == fw::Status::kOk) continue;
    const std::string at = "[" + std::to_string(j) + "]";
    if (!(stiffness(j) <= fw::limits::kMaxJointStiffness))
      scenario_fail(sc, stiffness_field + at,
                    "expected at most " + num_text(fw::limits::kMaxJointStiffness) + " N m/rad");
    if (!(damping(j) <= fw::limits::kMaxJointDamping))
      scenario_fail(sc, damping_field + at,
                    "expected at most " + num_text(fw::limits::kMaxJointDamping) + " N m s/rad");
    const double need = fw::limits::kMinDampingPerStiffness * dt * stiffness(j);
    scenario_fail(sc, damping_field + at,
                  num_text(damping(j)) + " N m s/rad is below " +
                      num_text(fw::limits::kMinDampingPerStiffness) +
                      " dt x stiffness = " + num_text(need) + " at dt = " + num_text(dt) +
                      " s (the firmware's discrete-time bound, docs/controller.md; raise " +
                      damping_field + " or lower " + stiffness_field + ")");
  }
}

// The controller refused the scenario (configure or start): ScenarioError naming the
// fields that feed the check, with the firmware's reason. Only what no scenario value
// can cause (not configured, an Ott partition) is an internal error.
[[noreturn]] void controller_fail(const Scenario& sc, fw::Status st, const char* when, double dt) {
  const std::string why =
      std::string("the controller refuses the ") + when + ": " + fw::status_name(st);
  switch (st) {
    case fw::Status::kInvalidInput:
      scenario_fail(
          sc, "q0 or qd0",
          why +
              " (its input guard: q0 within the model's joint limits + margin, |qd0| <= 3 qd_max, "
              "|tip force| <= f_max)");
    case fw::Status::kSingularStart:
      scenario_fail(sc, "q0",
                    why + ": expected a configuration away from the singularities of the tasks");
    case fw::Status::kInvalidGain:
    case fw::Status::kGainOutOfRange:
      scenario_fail(sc, "tasks[].kp, kd, kf_*, observer or collision",
                    why + " (dt = " + num_text(dt) + " s)");
    case fw::Status::kInvalidTarget:
    case fw::Status::kTargetOutOfRange:
      scenario_fail(sc, "tasks[].x_d, tasks[].f_d or null_space.q_d", why);
    case fw::Status::kObserverUnstable:
      scenario_fail(sc, "observer.gain", why + " (dt = " + num_text(dt) + " s)");
    case fw::Status::kInvalidSafetyLimit:
      scenario_fail(sc, "fallback.tau_ext_limit, sensing or dt", why);
    default:
      throw std::runtime_error(sc.file.string() + ": " + why);
  }
}

template <class Stack>
ControllerSetup make_for(const Scenario& sc, const RunOptions& ro, double dt) {
  constexpr std::size_t kTasks = static_cast<std::size_t>(Stack::kNumTasks);
  if (sc.tasks.size() != kTasks)
    scenario_fail(sc, "tasks",
                  "expected " + std::to_string(kTasks) + " tasks for " + stack_name(sc.stack));
  const model::Params mp = model::nominal_params();
  model::Workspace ws{};
  model::update_kinematics(mp, ws, sc.q0);
  const Vec3 tip_m = ws.frame[model::index(model::Frame::kTool)].p;
  const Vec3 wrist_m = ws.frame[model::index(model::Frame::kWrist)].p;
  const Mat3 R_tool = ws.frame[model::index(model::Frame::kTool)].R;

  auto ctrl = std::make_unique<fw::Controller<Stack>>(mp);
  fw::Config<Stack> cfg = fw::default_config<Stack>();
  for (std::size_t i = 0; i < kTasks; ++i) {
    const TaskScenario& t = sc.tasks[i];
    const fw::TaskSpec& spec = Stack::kTables.tasks[i];
    fw::TaskConfig& tc = cfg.tasks[i];
    const char* kind = spec.kind == fw::TaskKind::kForce         ? "force"
                       : spec.kind == fw::TaskKind::kOrientation ? "orientation"
                                                                 : "position";
    if (t.kind != kind)
      scenario_fail(sc, "tasks[" + std::to_string(i) + "].kind",
                    std::string("expected \"") + kind + "\" for " + stack_name(sc.stack));
    check_task_gains(sc, i, spec.kind, t, dt, cfg.safety.f_max);
    if (spec.kind == fw::TaskKind::kForce) {
      tc.gains.kf_p = t.kf_p;
      tc.gains.kf_i = t.kf_i;
      tc.gains.kf_d = t.kf_d;
      tc.gains.force_integral_limit = t.integral_limit;
      tc.target.f_d = t.f_d;
    } else {
      tc.gains.kp = t.kp;
      tc.gains.kd = t.kd;
      if (spec.kind == fw::TaskKind::kOrientation) {
        tc.target.R_d = R_tool;
      } else {
        const Vec3 p0 = spec.point == fw::TaskPoint::kWrist ? wrist_m : tip_m;
        tc.target.x_d = t.hold ? p0 : t.x_d;
        // Axes the task does not control keep the q0 value (only for the record).
        for (int c = 0; c < 3; ++c)
          if ((spec.axes & (1u << c)) == 0) tc.target.x_d[c] = p0[c];
      }
    }
  }
  const Vec7 q_d = sc.null_q_d.value_or(sc.q0);
  cfg.null_space.q_d = q_d;
  cfg.null_space.stiffness = sc.null_stiffness;
  cfg.null_space.damping = sc.null_damping;
  cfg.observer.gain = Vec7::Constant(sc.observer_gain);
  cfg.observer.discretization = sc.discretization == "euler"
                                    ? fw::ObserverDiscretization::kEuler
                                    : fw::ObserverDiscretization::kTrapezoid;
  cfg.observer.compensation = ro.observer;
  cfg.fallback.enabled = sc.fallback_enabled;
  cfg.fallback.tau_ext_limit = Vec7::Constant(sc.fallback_limit);
  cfg.fallback.stiffness = sc.fallback_stiffness;
  cfg.fallback.damping = sc.fallback_damping;
  check_joint_gains(sc, "null_space.stiffness", "null_space.damping", sc.null_stiffness,
                    sc.null_damping, dt);
  check_joint_gains(sc, "fallback.stiffness", "fallback.damping", sc.fallback_stiffness,
                    sc.fallback_damping, dt);
  check_joint_gains(sc, "collision.hold_stiffness", "collision.hold_damping",
                    sc.collision.hold_stiffness, sc.collision.hold_damping, dt);
  cfg.nominal_dt = dt;
  cfg.sensing = stated_sensor_model(sc);
  cfg.loop = fw::LoopDesign::for_margin_and_delay(sc.loop.inertia_margin, sc.loop.delay_cycles);
  cfg.loop.shaping = sc.loop.shaping;
  cfg.collision.enabled = sc.collision.enabled;  // collision.hpp (issue 12)
  cfg.collision.reaction = sc.collision.reaction == "continue" ? fw::CollisionReaction::kContinue
                           : sc.collision.reaction == "stop"   ? fw::CollisionReaction::kStop
                                                               : fw::CollisionReaction::kReflex;
  cfg.collision.hold_stiffness = sc.collision.hold_stiffness;
  cfg.collision.hold_damping = sc.collision.hold_damping;
  cfg.collision.velocity_window = sc.collision.velocity_window;
  cfg.collision.velocity_window_delay = sc.collision.velocity_window_delay;
  cfg.collision.velocity_window_baseline = sc.collision.velocity_window_baseline;
  if (sc.collision.derived_levels) {
    // The impact levels from the stated model uncertainty (derive_detection_levels()).
    cfg.collision.impact = fw::derive_detection_levels(
                               cfg.collision, cfg.sensing, fw::ModelUncertainty{},
                               cfg.observer.discretization == fw::ObserverDiscretization::kEuler,
                               inertia_row_bound(), dt)
                               .impact_model;
  }
  if (sc.collision.derived_window_levels) {
    // The velocity-window test's model term from the stated model uncertainty
    // (set_velocity_window_levels(); nothing with the window off).
    (void)fw::set_velocity_window_levels(
        cfg.collision, cfg.observer.gain,
        cfg.observer.discretization == fw::ObserverDiscretization::kEuler, cfg.sensing, dt);
  }
  if (sc.collision.noise_levels) {
    // The levels raised by the stated sensor noise through K_det (and the estimator when it
    // is on), z sigma with z from the stated false-alarm target (collision.hpp,
    // set_noise_levels()), with |M_j,:| bounded over the joint range.
    (void)scenario_noise_levels(sc, cfg.collision, q_d, dt);
  }
  // What the checks above and the scenario file validation leave to configure(): its
  // verdict, blamed on the fields that feed it.
  if (const fw::Status st = ctrl->configure(cfg); st != fw::Status::kOk)
    controller_fail(sc, st, "configuration", dt);

  ControllerSetup out;
  for (std::size_t i = 0; i < kTasks; ++i) {
    out.layout.specs.push_back(Stack::kTables.tasks[i]);
    out.layout.targets.push_back(cfg.tasks[i].target);
  }
  out.layout.contact_force = cfg.contact_force;
  out.layout.force_axes = Stack::kForceAxes;
  out.q_d = q_d;
  if (ro.transport == "canopen") {
    CanopenOptions co;
    co.dt = dt;
    // The rated torque is the joint's torque limit: 0x6072 = 1000 per mille clamps there,
    // whichever torque object carries the target.
    co.rated_torque = mp.tau_max;
    co.torque_object = board::parse_torque_object(ro.torque_object);
    const BusLayout layout = parse_bus_layout(ro.bus_layout);
    co.buses = layout.buses;
    co.pdo_format = layout.pdo_format;
    co.fault_at = ro.drive_fault_at;
    co.feedback_loss_at = ro.feedback_loss_at;
    co.feedback_loss_cycles = ro.feedback_loss_cycles;
    out.transport = std::make_unique<CanopenTransport<Stack>>(std::move(ctrl), co);
#ifdef LWRCTL_HAVE_SOCKETCAN
  } else if (ro.transport == "socketcan-plant") {
    // The controller is the other process (lwrctl-ctrl); this one only checks that the
    // scenario configures (the same checks as lwrctl-ctrl's), and its layout is the
    // ground truth's.
    // The nodes from the bus file the controller reads too (board::load_bus_file:
    // node-IDs, buses, FD, encoder counts, gear ratios, rated torques).
    const board::BusFile bf =
        board::load_bus_file(ro.bus_file.empty() ? default_bus_file() : ro.bus_file);
    SocketCanPlantOptions po;
    po.ifaces = ro.can_ifaces.empty() ? bf.ifaces : ro.can_ifaces;
    po.net = bf.facade;
    po.arm = bf.arm;
    // The nodes' dictionaries from the EDS files the bus file names (the same the
    // controller checks the identity against); a node without `eds` has the committed one.
    for (const board::NodeIdentity& id : bf.identity) {
      po.eds.at(id.slot) = id.source;
      // A bad EDS ends the plant with exit 3 (eds::Error: file, section, line) before
      // an interface opens.
      (void)emulated::dictionary_from_eds(emulated::eds::load(id.source), id.node);
    }
    // An EDS that reads well but lacks an object the emulator's behaviour uses is refused
    // by the node's constructor: build each node once on a scratch in-process bus, so that
    // this too is exit 3 (naming the EDS and the object) before an interface opens.
    try {
      hal::can::InprocBus scratch;
      emulated::HoldPlant hold;
      emulated::ConstantForce no_force;
      for (std::size_t j = 0; j < hal::kJointCount; ++j) {
        emulated::DriveConfig dc = drive_config(po.net, po.arm, j);
        dc.eds = po.eds[j];
        emulated::EmulatedDrive trial(*scratch.attach(), hold, dc);
      }
      emulated::SensorConfig sensor_cfg = sensor_config(po.net);
      sensor_cfg.eds = po.eds[hal::kSensorSlot];
      emulated::EmulatedForceSensor trial(*scratch.attach(), no_force, sensor_cfg);
    } catch (const std::invalid_argument& e) {
      throw board::ConfigError(e.what());
    }
    po.dt = dt;
    po.rt_priority = ro.rt_priority;
    po.start_timeout_s = ro.startup_timeout_s;
    po.sync_timeout_s = ro.sync_timeout_s;
    out.transport = std::make_unique<SocketCanPlantTransport>(po);
#endif
  } else {
    out.transport = std::make_unique<DirectTransport<Stack>>(std::move(ctrl));
  }
  return out;
}

}  // namespace

void scenario_fail(const Scenario& sc, const std::string& field, const std::string& what) {
  throw ScenarioError(sc.file.string() + ": field '" + field + "': " + what);
}

RunPlan plan_run(const Scenario& sc, const RunOptions& ro) {
  RunPlan p;
  p.dt = sc.dt;
  if (!(std::isfinite(p.dt) && p.dt > 0))
    scenario_fail(sc, "dt", "expected a positive number of seconds");
  p.duration = ro.duration.value_or(sc.duration);
  if (!(std::isfinite(p.duration) && p.duration >= p.dt))
    limit_fail(sc, ro, "duration", "expected at least one step of dt = " + num_text(p.dt) + " s");
  const double steps = std::round(p.duration / p.dt);
  const double max_steps = static_cast<double>(ro.limits.max_steps);
  if (!(steps <= max_steps))
    limit_fail(sc, ro, "duration",
               num_text(p.duration) + " s is " + num_text(steps) +
                   " steps of dt = " + num_text(p.dt) + " s; at most " +
                   std::to_string(ro.limits.max_steps) + " steps (" + num_text(max_steps * p.dt) +
                   " s) are allowed (" + ro.names.max_steps + " raises the limit)");
  p.steps = std::lround(p.duration / p.dt);
  return p;
}

void check_csv_bound(const Scenario& sc, const RunOptions& ro, const RunPlan& plan,
                     const TaskLayout& layout) {
  const std::uintmax_t every = static_cast<std::uintmax_t>(sc.csv_every > 0 ? sc.csv_every : 1);
  const std::uintmax_t steps = static_cast<std::uintmax_t>(plan.steps);
  const std::uintmax_t rows = (steps + every - 1) / every;
  const std::uintmax_t row = CsvWriter::max_row_bytes(layout, plan.duration);
  const std::uintmax_t head = CsvWriter::header(layout).size();
  const std::uintmax_t limit = ro.limits.max_csv_bytes;
  if (head <= limit && rows <= (limit - head) / row) return;
  const std::string size =
      num_text(static_cast<double>(head) + static_cast<double>(rows) * static_cast<double>(row));
  const std::string what = "the CSV could reach " + size + " bytes (" + std::to_string(rows) +
                           " rows of up to " + std::to_string(row) + " bytes), above " +
                           ro.names.max_csv_bytes + " " + std::to_string(limit);
  if (ro.duration)
    limit_fail(sc, ro, "duration",
               what + " (a shorter run, or raise " + ro.names.max_csv_bytes + ")");
  const std::uintmax_t max_rows = head <= limit ? (limit - head) / row : 0;
  if (max_rows == 0) scenario_fail(sc, "csv_every", what + "; raise " + ro.names.max_csv_bytes);
  const std::uintmax_t min_every = (steps + max_rows - 1) / max_rows;
  scenario_fail(sc, "csv_every",
                what + ": expected a whole number from " + std::to_string(min_every) +
                    " to 1000000 for this run, or raise " + ro.names.max_csv_bytes);
}

RobotDescription load_robot(const Scenario& sc) {
  try {
    return load_description(sc.robot_file);
  } catch (const std::exception& e) {
    scenario_fail(sc, "robot", std::string("cannot use the robot parameter file: ") + e.what());
  }
}

PlantOptions plant_options(const Scenario& sc, const RobotDescription& desc, double dt) {
  PlantOptions po = sc.plant;
  po.dt = dt;
  const auto T0 = dh_forward(desc, sc.q0);
  const Vec3 tip0 = T0[7].block<3, 3>(0, 0) * desc.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
  if (po.platform.enabled && sc.platform_gap_below_tip)
    po.platform.top_center = tip0 - Vec3(0, 0, *sc.platform_gap_below_tip);
  return po;
}

ControllerSetup make_controller(const Scenario& sc, const RunOptions& ro, double dt) {
  switch (sc.stack) {
    case StackKind::kCaseI:
      return make_for<fw::CaseI>(sc, ro, dt);
    case StackKind::kCaseII:
      return make_for<fw::CaseII>(sc, ro, dt);
    case StackKind::kCaseIII:
      return make_for<fw::CaseIII>(sc, ro, dt);
  }
  throw std::logic_error("unknown stack");
}

void start_controller(const Scenario& sc, Transport& transport, const Measurement& first,
                      double dt) {
  if (const fw::Status st = transport.start(first); st != fw::Status::kOk)
    controller_fail(sc, st, "start at q0", dt);
}

}  // namespace lwrctl::sim
