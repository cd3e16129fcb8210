#pragma once
// Every leaf field of a Config, with its name: the one list that the Python bindings
// (naming the fields a refused configure() blames) and the board program's controller
// file (firmware/boards/linux, docs/boards.md "Controller file": a key per field) read.
// A field added to Config and not here is neither readable from a file nor named in an
// error (tests/firmware/test_config_fields.cpp checks the list against the structs'
// sizes, so that it cannot fall behind silently).
//
// visit_config_fields(a, b, f) calls f(section, task, key, field of a, same field of b)
// for every leaf: section "tasks" with task = the flat task index and key "gains.kp"
// etc., section "null_space" / "observer" / ... with task = -1, and section "" for the
// top-level fields (contact_force, nominal_dt). Names are the C++ member paths. No
// allocation: plain string literals.
#include "lwrctl/firmware/config.hpp"

namespace lwrctl::firmware {

template <class Stack, class F>
void visit_config_fields(Config<Stack>& a, const Config<Stack>& b, F&& f) {
  for (std::size_t i = 0; i < a.tasks.size(); ++i) {
    const int t = static_cast<int>(i);
    TaskConfig& ta = a.tasks[i];
    const TaskConfig& tb = b.tasks[i];
    f("tasks", t, "gains.kp", ta.gains.kp, tb.gains.kp);
    f("tasks", t, "gains.kd", ta.gains.kd, tb.gains.kd);
    f("tasks", t, "gains.kf_p", ta.gains.kf_p, tb.gains.kf_p);
    f("tasks", t, "gains.kf_i", ta.gains.kf_i, tb.gains.kf_i);
    f("tasks", t, "gains.kf_d", ta.gains.kf_d, tb.gains.kf_d);
    f("tasks", t, "gains.force_integral_limit", ta.gains.force_integral_limit,
      tb.gains.force_integral_limit);
    f("tasks", t, "target.x_d", ta.target.x_d, tb.target.x_d);
    f("tasks", t, "target.xd_d", ta.target.xd_d, tb.target.xd_d);
    f("tasks", t, "target.xdd_d", ta.target.xdd_d, tb.target.xdd_d);
    f("tasks", t, "target.R_d", ta.target.R_d, tb.target.R_d);
    f("tasks", t, "target.f_d", ta.target.f_d, tb.target.f_d);
  }
  f("null_space", -1, "q_d", a.null_space.q_d, b.null_space.q_d);
  f("null_space", -1, "stiffness", a.null_space.stiffness, b.null_space.stiffness);
  f("null_space", -1, "damping", a.null_space.damping, b.null_space.damping);
  f("observer", -1, "gain", a.observer.gain, b.observer.gain);
  f("observer", -1, "discretization", a.observer.discretization, b.observer.discretization);
  f("observer", -1, "torque_timing", a.observer.torque_timing, b.observer.torque_timing);
  f("observer", -1, "compensation", a.observer.compensation, b.observer.compensation);
  f("basis", -1, "ott_columns", a.basis.ott_columns, b.basis.ott_columns);
  f("basis", -1, "svd_rcond", a.basis.svd_rcond, b.basis.svd_rcond);
  f("dls", -1, "threshold", a.dls.threshold, b.dls.threshold);
  f("dls", -1, "max_damping", a.dls.max_damping, b.dls.max_damping);
  f("fallback", -1, "enabled", a.fallback.enabled, b.fallback.enabled);
  f("fallback", -1, "tau_ext_limit", a.fallback.tau_ext_limit, b.fallback.tau_ext_limit);
  f("fallback", -1, "exit_fraction", a.fallback.exit_fraction, b.fallback.exit_fraction);
  f("fallback", -1, "hold_time", a.fallback.hold_time, b.fallback.hold_time);
  f("fallback", -1, "blend_in_time", a.fallback.blend_in_time, b.fallback.blend_in_time);
  f("fallback", -1, "blend_out_time", a.fallback.blend_out_time, b.fallback.blend_out_time);
  f("fallback", -1, "stiffness", a.fallback.stiffness, b.fallback.stiffness);
  f("fallback", -1, "damping", a.fallback.damping, b.fallback.damping);
  f("safety", -1, "torque_scale", a.safety.torque_scale, b.safety.torque_scale);
  f("safety", -1, "joint_limit_margin", a.safety.joint_limit_margin, b.safety.joint_limit_margin);
  f("safety", -1, "q_invalid_margin", a.safety.q_invalid_margin, b.safety.q_invalid_margin);
  f("safety", -1, "qd_invalid_factor", a.safety.qd_invalid_factor, b.safety.qd_invalid_factor);
  f("safety", -1, "f_max", a.safety.f_max, b.safety.f_max);
  f("safety", -1, "dt_max", a.safety.dt_max, b.safety.dt_max);
  f("safety", -1, "brake_time", a.safety.brake_time, b.safety.brake_time);
  f("safety", -1, "stale_hold_cycles", a.safety.stale_hold_cycles, b.safety.stale_hold_cycles);
  f("safety", -1, "stale_fault_cycles", a.safety.stale_fault_cycles, b.safety.stale_fault_cycles);
  f("sensing", -1, "plausibility", a.sensing.plausibility, b.sensing.plausibility);
  f("sensing", -1, "encoder_counts_per_rev", a.sensing.encoder_counts_per_rev,
    b.sensing.encoder_counts_per_rev);
  f("sensing", -1, "q_noise", a.sensing.q_noise, b.sensing.q_noise);
  f("sensing", -1, "qd_noise", a.sensing.qd_noise, b.sensing.qd_noise);
  f("sensing", -1, "gate_sigmas", a.sensing.gate_sigmas, b.sensing.gate_sigmas);
  f("sensing", -1, "unmodelled_torque", a.sensing.unmodelled_torque, b.sensing.unmodelled_torque);
  f("sensing", -1, "prediction_delay_cycles", a.sensing.prediction_delay_cycles,
    b.sensing.prediction_delay_cycles);
  f("sensing", -1, "bias_time", a.sensing.bias_time, b.sensing.bias_time);
  f("sensing", -1, "max_replaced_cycles", a.sensing.max_replaced_cycles,
    b.sensing.max_replaced_cycles);
  f("sensing", -1, "tare_force_at_start", a.sensing.tare_force_at_start,
    b.sensing.tare_force_at_start);
  f("sensing", -1, "force_bias_limit", a.sensing.force_bias_limit, b.sensing.force_bias_limit);
  f("sensing", -1, "estimator", a.sensing.estimator, b.sensing.estimator);
  f("sensing", -1, "estimator_process_scale", a.sensing.estimator_process_scale,
    b.sensing.estimator_process_scale);
  f("sensing", -1, "estimator_position", a.sensing.estimator_position,
    b.sensing.estimator_position);
  f("loop", -1, "shaping", a.loop.shaping, b.loop.shaping);
  f("loop", -1, "damping_bound", a.loop.damping_bound, b.loop.damping_bound);
  f("loop", -1, "stiffness_bound", a.loop.stiffness_bound, b.loop.stiffness_bound);
  f("collision", -1, "enabled", a.collision.enabled, b.collision.enabled);
  f("collision", -1, "lower", a.collision.lower, b.collision.lower);
  f("collision", -1, "upper", a.collision.upper, b.collision.upper);
  f("collision", -1, "impact", a.collision.impact, b.collision.impact);
  f("collision", -1, "speed_margin", a.collision.speed_margin, b.collision.speed_margin);
  f("collision", -1, "margin_hold_cycles", a.collision.margin_hold_cycles,
    b.collision.margin_hold_cycles);
  f("collision", -1, "velocity_window", a.collision.velocity_window, b.collision.velocity_window);
  f("collision", -1, "velocity_window_delay", a.collision.velocity_window_delay,
    b.collision.velocity_window_delay);
  f("collision", -1, "velocity_window_baseline", a.collision.velocity_window_baseline,
    b.collision.velocity_window_baseline);
  f("collision", -1, "velocity_window_torque", a.collision.velocity_window_torque,
    b.collision.velocity_window_torque);
  f("collision", -1, "velocity_window_margin", a.collision.velocity_window_margin,
    b.collision.velocity_window_margin);
  f("collision", -1, "velocity_window_friction", a.collision.velocity_window_friction,
    b.collision.velocity_window_friction);
  f("collision", -1, "velocity_window_stop_speed", a.collision.velocity_window_stop_speed,
    b.collision.velocity_window_stop_speed);
  f("collision", -1, "inertia_error", a.collision.inertia_error, b.collision.inertia_error);
  f("collision", -1, "startup_blanking", a.collision.startup_blanking,
    b.collision.startup_blanking);
  f("collision", -1, "residual_noise", a.collision.residual_noise, b.collision.residual_noise);
  f("collision", -1, "impact_noise", a.collision.impact_noise, b.collision.impact_noise);
  f("collision", -1, "false_alarms_per_hour", a.collision.false_alarms_per_hour,
    b.collision.false_alarms_per_hour);
  f("collision", -1, "noise_sigmas", a.collision.noise_sigmas, b.collision.noise_sigmas);
  f("collision", -1, "noise_row_bound", a.collision.noise_row_bound, b.collision.noise_row_bound);
  f("collision", -1, "isolation_noise_sigmas", a.collision.isolation_noise_sigmas,
    b.collision.isolation_noise_sigmas);
  f("collision", -1, "release_fraction", a.collision.release_fraction,
    b.collision.release_fraction);
  f("collision", -1, "isolation_level", a.collision.isolation_level, b.collision.isolation_level);
  f("collision", -1, "isolation_fraction", a.collision.isolation_fraction,
    b.collision.isolation_fraction);
  f("collision", -1, "detection_gain", a.collision.detection_gain, b.collision.detection_gain);
  f("collision", -1, "impact_corner", a.collision.impact_corner, b.collision.impact_corner);
  f("collision", -1, "reaction", a.collision.reaction, b.collision.reaction);
  f("collision", -1, "reflex_gain", a.collision.reflex_gain, b.collision.reflex_gain);
  f("collision", -1, "reflex_time", a.collision.reflex_time, b.collision.reflex_time);
  f("collision", -1, "stop_deceleration", a.collision.stop_deceleration,
    b.collision.stop_deceleration);
  f("collision", -1, "hold_stiffness", a.collision.hold_stiffness, b.collision.hold_stiffness);
  f("collision", -1, "hold_damping", a.collision.hold_damping, b.collision.hold_damping);
  f("collision", -1, "isolation_tie_fraction", a.collision.isolation_tie_fraction,
    b.collision.isolation_tie_fraction);
  f("collision", -1, "isolation_tie_level", a.collision.isolation_tie_level,
    b.collision.isolation_tie_level);
  f("collision", -1, "isolation_stations_per_cycle", a.collision.isolation_stations_per_cycle,
    b.collision.isolation_stations_per_cycle);
  f("collision", -1, "friction_coefficient", a.collision.friction_coefficient,
    b.collision.friction_coefficient);
  f("collision", -1, "isolation_tool_sensor", a.collision.isolation_tool_sensor,
    b.collision.isolation_tool_sensor);
  f("collision", -1, "tool_sensor_fraction", a.collision.tool_sensor_fraction,
    b.collision.tool_sensor_fraction);
  f("collision", -1, "isolation_prefer_seen_joint", a.collision.isolation_prefer_seen_joint,
    b.collision.isolation_prefer_seen_joint);
  f("collision", -1, "isolation_junction_distance", a.collision.isolation_junction_distance,
    b.collision.isolation_junction_distance);
  f("collision", -1, "isolation_poor_fit", a.collision.isolation_poor_fit,
    b.collision.isolation_poor_fit);
  f("collision", -1, "shapes", a.collision.shapes, b.collision.shapes);
  f("", -1, "contact_force", a.contact_force, b.contact_force);
  f("", -1, "nominal_dt", a.nominal_dt, b.nominal_dt);
}

}  // namespace lwrctl::firmware
