#pragma once
// Set-up of a run: the run plan (steps, limits), the plant options and the firmware
// controller (scenario -> firmware Config), wrapped in a Transport.
#include <memory>

#include "lwrctl/firmware/collision.hpp"
#include "lwrctl/sim/runner.hpp"
#include "lwrctl/sim/transport.hpp"
#include "plant/ground_truth.hpp"

namespace lwrctl::sim {

struct RunPlan {
  double duration = 0, dt = 0;
  long steps = 0;
};

// Duration (the scenario's or RunOptions::duration) and step count, checked against
// RunOptions::limits.max_steps. Throws ScenarioError naming 'duration' when the
// scenario's values are at fault, std::invalid_argument when --duration is.
RunPlan plan_run(const Scenario& sc, const RunOptions& ro);

// The CSV size bound (rows x the longest row) against limits.max_csv_bytes; throws
// like plan_run ('csv_every' for the scenario).
void check_csv_bound(const Scenario& sc, const RunOptions& ro, const RunPlan& plan,
                     const TaskLayout& layout);

// The robot parameter file of the scenario; ScenarioError naming 'robot' if unusable.
RobotDescription load_robot(const Scenario& sc);

// The scenario's plant options with dt and the platform placed relative to the tool
// tip at q0 (platform.gap_below_tip).
PlantOptions plant_options(const Scenario& sc, const RobotDescription& desc, double dt);

// The firmware's inertia_row_bound() of the nominal model, computed once: the inertia bound
// of the levels' noise margin (collision noise_levels) [kg m^2].
Vec7 inertia_row_bound();

// The sensor model a scenario states to the controller (its "sensing" block; the rest
// the firmware's defaults).
firmware::SensorModel stated_sensor_model(const Scenario& sc);

// The collision levels' noise terms for the scenario's stated sensor model (collision
// noise_levels) written into cc: the firmware's set_noise_levels() with the nominal model,
// inertia_row_bound(), the scenario's observer discretization and noise_at_pose, and, with
// the velocity estimator on, its filter at the null-space target q_d. Returns the derivation.
firmware::DetectionLevels scenario_noise_levels(const Scenario& sc, firmware::CollisionConfig& cc,
                                                const Vec7& q_d, double dt);

struct ControllerSetup {
  std::unique_ptr<Transport> transport;  // configured, not started
  TaskLayout layout;                     // tasks, targets and contact-force split as configured
  Vec7 q_d = Vec7::Zero();               // null-space target
};

// Scenario -> firmware Config<Stack> for sc.stack (targets from the nominal model at
// q0), configured, in a DirectTransport. Throws ScenarioError if the controller
// rejects the configuration.
ControllerSetup make_controller(const Scenario& sc, const RunOptions& ro, double dt);

// Controller::start at the first measurement; ScenarioError naming the field at fault.
void start_controller(const Scenario& sc, Transport& transport, const Measurement& first,
                      double dt);

// ScenarioError "<file>: field '<field>': <what>".
[[noreturn]] void scenario_fail(const Scenario& sc, const std::string& field,
                                const std::string& what);

}  // namespace lwrctl::sim
