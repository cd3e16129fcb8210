#pragma once
// Scenario files (sim_host/scenarios/*.json): the paper's case studies as data.
// Parsing errors throw ScenarioError with the file and the field path, e.g.
//   "case1.json: field 'pushes[2].force': expected an array of 3 numbers",
// and for numbers out of their accepted range the range, e.g.
//   "case1.json: field 'dt': 1e-08 s is outside the accepted range [1e-05, 0.01] s".
// Nothing is silently ignored: duplicate keys, fields of another task kind, pushes
// naming no interval or acting outside the run are errors (docs/results.md lists the
// accepted ranges).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "lwrctl/firmware/config.hpp"
#include "lwrctl/sim/description.hpp"
#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {

// The plant encoder's accepted resolution (plant.sensor.encoder_counts_per_rev; 0: none).
inline constexpr double kEncoderCountsMin = 1000, kEncoderCountsMax = 1e12;

struct ScenarioError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum class StackKind { kCaseI, kCaseII, kCaseIII };

struct TaskScenario {
  std::string kind;         // "force", "position", "orientation"
  std::string point;        // "tool_tip", "wrist"
  bool hold = true;         // target = the value at q0 (position, orientation)
  Vec3 x_d = Vec3::Zero();  // position target (only the task's axes matter)
  Vec3 kp = Vec3::Zero(), kd = Vec3::Zero();
  double f_d = 0, kf_p = 0, kf_i = 0, kf_d = 0, integral_limit = 0;
  std::string label;  // for tables and plots, e.g. "tip xy (level 1)"
};

struct Interval {
  std::string name;
  double start = 0, end = 0;
};

// The firmware's collision pipeline (firmware/collision.hpp; docs/collisions.md): off
// unless the scenario has "collision": {"enabled": true, "reaction": ...}.
struct CollisionScenario {
  bool enabled = false;
  std::string reaction = "reflex";  // "continue", "reflex", "stop"
  // The levels raised by the noise of the stated sensor model ("sensing": qd_noise;
  // firmware detection_noise(), docs/collisions.md "Sensor noise"). Off: the levels of
  // exact sensors, whatever the stated noise.
  bool noise_levels = false;
  // The impact levels from the stated model uncertainty (firmware
  // derive_detection_levels(): friction reversal and intended ramps through r_hp's band
  // pass) instead of the tuned CollisionConfig::impact (docs/collisions.md, "Levels from
  // the stated uncertainty"). Off: the tuned ones.
  bool derived_levels = false;
  // With noise_levels: the noise terms at the arm's pose (|M_j,:|(q) each cycle) instead
  // of their bound over the joint range (CollisionConfig::noise_row_bound). false: the bound.
  bool noise_at_pose = true;
  // The velocity-window impact test (firmware CollisionConfig::velocity_window, N cycles,
  // 0 off) and the sensor delay it aligns with (velocity_window_delay); docs/collisions.md
  // "The velocity-window test". With noise_levels the levels' z is then that of 21 signals.
  int velocity_window = firmware::CollisionConfig{}.velocity_window;
  int velocity_window_delay = firmware::CollisionConfig{}.velocity_window_delay;
  int velocity_window_baseline = firmware::CollisionConfig{}.velocity_window_baseline;  // 0: none
  // The window's model term from the stated model uncertainty (firmware
  // velocity_window_model(): t_W and s) instead of the tuned velocity_window_torque and
  // velocity_window_margin. Off: the tuned ones.
  bool derived_window_levels = false;
  // The joint impedance after the reflex or the stop (firmware CollisionConfig::
  // hold_stiffness, hold_damping; its damping is also the reflex's D). The firmware's
  // defaults are for dt <= 2 ms (damping >= 4 dt stiffness, config.hpp limits).
  Vec7 hold_stiffness = firmware::CollisionConfig{}.hold_stiffness;
  Vec7 hold_damping = firmware::CollisionConfig{}.hold_damping;
};

// The controller's stated sensor model (firmware sensing.hpp, Config::sensing): what the
// controller is told about its sensors, not what the plant's sensors do (plant.sensor).
// The defaults are the firmware's (the robustness study's design region).
struct SensingScenario {
  bool plausibility = firmware::SensorModel{}.plausibility;
  double encoder_counts_per_rev = firmware::SensorModel{}.encoder_counts_per_rev;
  double q_noise = firmware::SensorModel{}.q_noise;
  double qd_noise = firmware::SensorModel{}.qd_noise;
  bool tare_force_at_start = firmware::SensorModel{}.tare_force_at_start;
  bool estimator = firmware::SensorModel{}.estimator;  // the velocity estimator (sensing.hpp)
  double estimator_process_scale = firmware::SensorModel{}.estimator_process_scale;
  bool estimator_position = firmware::SensorModel{}.estimator_position;
};

// The joint-space loops' design (firmware config.hpp, LoopDesign::for_margin_and_delay);
// shaping false: the paper's eq. 26 as printed.
struct LoopScenario {
  bool shaping = true;
  double inertia_margin = firmware::limits::kInertiaMargin;
  int delay_cycles = firmware::limits::kDesignDelayCycles;
};

struct Scenario {
  std::filesystem::path file;
  std::string name, description;
  StackKind stack = StackKind::kCaseIII;
  double duration = 10, dt = 1e-3;
  Vec7 q0 = Vec7::Zero(), qd0 = Vec7::Zero();
  std::vector<TaskScenario> tasks;
  std::optional<Vec7> null_q_d;  // default: q0
  Vec7 null_stiffness = Vec7::Constant(10),
       null_damping = (Vec7() << 2, 2, 2, 2, 1, 1, 0.2).finished();
  double observer_gain = 50;
  std::string discretization = "trapezoid";
  bool fallback_enabled = true;
  double fallback_limit = 40;  // N m on every joint
  // The section 5.4 joint impedance (firmware FallbackConfig::stiffness, damping). The
  // firmware's defaults are for dt <= 1 ms (damping >= 4 dt stiffness, config.hpp limits).
  Vec7 fallback_stiffness = firmware::FallbackConfig{}.stiffness;
  Vec7 fallback_damping = firmware::FallbackConfig{}.damping;
  PlantOptions plant;
  std::optional<double> platform_gap_below_tip;  // m; else plant.platform.top_center
  std::vector<Push> pushes;
  CollisionScenario collision;  // impactors: plant.impactors ("impacts")
  SensingScenario sensing;
  LoopScenario loop;
  // Reporting windows. A file without "intervals" gets one per push label, from its
  // first push's start to its last push's end.
  std::vector<Interval> intervals;
  std::filesystem::path robot_file;
  int csv_every = 2;  // log every n-th cycle
};

Scenario load_scenario(const std::filesystem::path& file);
// The same from a parsed document (duplicate keys are the caller's matter); `file` names
// it in messages and becomes Scenario::file.
Scenario scenario_from_json(const nlohmann::json& j, const std::filesystem::path& file);
// "case1" -> <source>/sim_host/scenarios/case1.json; a path is used as is.
std::filesystem::path scenario_path(const std::string& name_or_path);
const char* stack_name(StackKind);

}  // namespace lwrctl::sim
