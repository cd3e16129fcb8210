#pragma once
// Bullet (float64) btMultiBody plant of the 7R arm, built at run time from the robot
// parameter file. Featherstone's articulated-body dynamics in Bullet are an
// implementation independent of the generated model: agreement between the two is
// evidence that both are right (tests/sim/plant_test.cpp).
#include <array>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "lwrctl/sim/description.hpp"

namespace lwrctl::sim {

// A scripted "human" push: a world-frame force at a point fixed on a link, applied as
// link force plus r x f torque every step, with smooth (cosine) ramps at both ends.
struct Push {
  std::string interval;     // the paper's interval label: "A", "B", "C", "D"
  int link = 1;             // 1..7
  Vec3 point = Vec3::Zero();  // in DH frame `link`
  Vec3 force = Vec3::Zero();  // world frame, N, at full value
  double t_start = 0, t_end = 0;  // s; zero outside [t_start, t_end]
  double ramp = 0.2;              // s; full value in [t_start + ramp, t_end - ramp]
  [[nodiscard]] double scale(double t) const;
};

// A static box whose contact with the tool is a spring-damper (eq. 40: K_env, C_env).
struct PlatformOptions {
  bool enabled = false;
  Vec3 top_center = Vec3::Zero();          // m, world; centre of the top face
  Vec3 half_extents = Vec3(0.15, 0.15, 0.02);
  double stiffness = 5000;                 // N/m
  double damping = 50;                     // N s/m
  double friction = 0.5;                   // Coulomb coefficient tool-platform
};

// A real impact (issue 12): a dynamic Bullet sphere (mass, radius, no gravity) that strikes
// a link through Bullet's contact solver, so the force profile is the plant's. Until its
// first contact it moves on a scripted straight path: every step it is placed on the line
// through the target point (fixed on the link, so the path follows the moving arm) along
// `direction`, at the gap speed x (time - t_now) - radius, with the velocity
// speed x direction + the target's velocity; it reaches the target at `time` with the
// relative speed `speed`. From the first contact on it is free (momentum m v).
// Contact: a spring-damper (setContactStiffnessAndDamping, the robot side rigid).
struct Impactor {
  int link = 4;                    // 1..7, the link the path aims at
  Vec3 point = Vec3::Zero();       // target point on the link's surface, DH frame `link`
  Vec3 direction = -Vec3::UnitX(); // world, travel direction (normalized by the plant)
  double speed = 1.0;              // m/s, relative to the target point
  double mass = 2.0;               // kg
  double radius = 0.05;            // m
  double time = 0.5;               // s, the sphere's surface reaches the target
  double lead = 0.05;              // s of scripted path shown before `time`
  double stiffness = 2e4;          // N/m, contact
  double damping = 20;             // N s/m, contact
  // A pushing body: for push_time s after its first contact it is driven on along
  // `direction` at `speed` (world, whatever the contact force: as if of infinite mass),
  // then held where it is for hold_time s (a clamp), then free. 0: free from its first
  // contact (an impact).
  double push_time = 0;            // s
  double hold_time = 0;            // s
};

// Ground truth of one impactor from the contact manifolds (force on the robot).
struct ImpactTruth {
  bool contact = false;            // in contact in the last step
  int link = 0;                    // link of the largest contact force in the last step
  Vec3 force = Vec3::Zero();       // total force on the robot in the last step (impulse / dt)
  Vec3 point = Vec3::Zero();       // world, force-weighted contact point of the last step
  Vec7 tau_ext = Vec7::Zero();     // its joint torque, -sum J_c^T f (eq. 1 sign)
  // Over the run:
  double first_time = -1;          // s, plant time at the end of the first contact step
  int first_link = 0;
  Vec3 first_point = Vec3::Zero(); // world
  Vec3 first_point_local = Vec3::Zero();  // DH frame of first_link
  double last_time = -1;           // s, last step in contact
  double peak_force = 0;           // N, largest |force|
  Vec3 impulse = Vec3::Zero();     // N s, integral of the force
  int links_touched = 0;           // bit (link - 1)
};

inline constexpr int kMaxSensorDelay = 5;

// A one-sample glitch of one joint's position or velocity reading (issue 18): the
// measurement taken at plant time `time` (the first one at or after it) reads `size` off.
struct SensorGlitch {
  double time = 0;            // s
  int joint = 1;              // 1..7
  bool velocity = false;      // false: q [rad], true: qd [rad/s]
  double size = 0;
};

struct SensorOptions {
  double encoder_counts_per_rev = 0;  // 0: no quantization of q
  double q_noise = 0, qd_noise = 0;   // standard deviations, rad and rad/s
  int delay_cycles = 0;  // q, qd and force are this many cycles old (0..kMaxSensorDelay)
  double force_noise = 0;             // N, standard deviation per axis
  Vec3 force_bias = Vec3::Zero();     // N, added to every force reading
  std::vector<SensorGlitch> glitches;  // in time order
  std::uint64_t seed = 1;
};

// Plant-side model errors (the controller's model stays nominal).
struct MismatchOptions {
  double mass_scale = 1.0;     // scales every link mass and inertia
  Vec7 link_mass_scale = Vec7::Ones();  // per link, on top of mass_scale (mass and inertia)
  double inertia_scale = 1.0;  // extra factor on the inertias only
  Vec7 viscous = Vec7::Zero(); // N m s/rad
  Vec7 coulomb = Vec7::Zero(); // N m, as a velocity constraint with bounded impulse
};

struct PlantOptions {
  double dt = 0.001;            // s, fixed step
  int solver_iterations = 50;   // contact solver (PGS) iterations
  double tool_radius = 0.005;   // m; tool-tip sphere, its lowest point is the tool tip
  PlatformOptions platform;
  SensorOptions sensor;
  MismatchOptions mismatch;
  std::vector<Impactor> impactors;  // real impacts (issue 12)
};

struct Measurement {
  Vec7 q = Vec7::Zero(), qd = Vec7::Zero();
  // Force the robot applies to the environment at the tool tip, base frame (the F/T
  // sensor reading in the convention of f_f, eq. 40: negative z when pressing down).
  Vec3 tip_force = Vec3::Zero();
  // What is new this cycle (a bus transport clears the bits of missing feedback PDOs;
  // firmware::Input::joints_fresh / force_fresh).
  std::uint8_t joints_fresh = 0x7F;
  bool force_fresh = true;
};

struct Pose {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
};

class Plant {
 public:
  Plant(const RobotDescription&, const PlantOptions&);
  ~Plant();
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  void reset(const Vec7& q, const Vec7& qd);
  void set_pushes(std::vector<Push> pushes) { pushes_ = std::move(pushes); }

  // One fixed step of dt with the commanded joint torques (plus friction and pushes).
  void step(const Vec7& tau_cmd);

  [[nodiscard]] double time() const { return time_; }
  [[nodiscard]] double dt() const { return opt_.dt; }
  [[nodiscard]] Vec7 q() const;
  [[nodiscard]] Vec7 qd() const;
  // (qd after - qd before) / dt of the last step: the articulated-body acceleration.
  [[nodiscard]] const Vec7& qdd() const { return qdd_; }
  // Sensor readings after the last step, with the configured quantization/noise/delay.
  Measurement measure();

  // Ground truth, all from Bullet's state.
  [[nodiscard]] Pose frame(int i) const;  // DH frame i (0 = base, 7 = flange), world
  [[nodiscard]] Vec3 tool_tip() const;
  [[nodiscard]] Mat67 point_jacobian(int link, const Vec3& point_in_dh) const;
  // Contact force on the robot's tool from the platform (contact impulses / dt).
  [[nodiscard]] const Vec3& contact_force_on_tool() const { return contact_force_; }
  // The impactors' force on link 7 (the tool), on the robot [N]: the tool's force sensor
  // (measure()) sees it with the platform's; the ground truth keeps it apart
  // (tau_ext_impacts).
  [[nodiscard]] const Vec3& impact_force_on_tool() const { return impact_force_on_tool_; }
  // Contact force on the other links (unintended contacts), and its joint torque.
  [[nodiscard]] const Vec7& tau_other_contacts() const { return tau_other_contacts_; }
  // True tau_ext of the pushes active in the last step: -sum J_c^T F (eq. 1 sign).
  [[nodiscard]] const Vec7& tau_ext_pushes() const { return tau_ext_pushes_; }
  // Ground truth of the impactors (PlantOptions::impactors, same order).
  [[nodiscard]] const std::vector<ImpactTruth>& impacts() const { return impacts_; }
  // True tau_ext of every impactor contact in the last step (eq. 1 sign).
  [[nodiscard]] const Vec7& tau_ext_impacts() const { return tau_ext_impacts_; }
  // World position of impactor i's centre.
  [[nodiscard]] Vec3 impactor_position(std::size_t i) const;
  // Collision geometry of link (1..7) in its DH frame: a cylinder (centre, unit axis,
  // half length, radius) or, for link 7, the tool sphere (half_length 0).
  struct LinkShape {
    Vec3 center = Vec3::Zero(), axis = Vec3::UnitZ();
    double half_length = 0, radius = 0;
  };
  [[nodiscard]] const LinkShape& link_shape(int link) const {
    return shapes_[static_cast<std::size_t>(link - 1)];
  }
  // Friction torque applied in the last step (viscous + Coulomb).
  [[nodiscard]] const Vec7& tau_friction() const { return tau_friction_; }
  // Bullet's clamp on every joint velocity [rad/s]: a plant there has left physics.
  [[nodiscard]] double max_joint_velocity() const;
  // Platform top minus the lowest point of the tool sphere (> 0: penetration).
  [[nodiscard]] double penetration() const;
  [[nodiscard]] int num_multibody_constraints() const;
  [[nodiscard]] int num_coulomb_motors() const;
  // Link (1..7) properties as built in Bullet: mass, principal inertia, COM (world).
  [[nodiscard]] double link_mass(int link) const;
  [[nodiscard]] Vec3 link_com(int link) const;
  [[nodiscard]] Mat3 link_inertia_world(int link) const;
  [[nodiscard]] double linear_damping() const;
  [[nodiscard]] double angular_damping() const;
  [[nodiscard]] bool gyro_term() const;

 private:
  struct Bullet;
  void read_contacts();
  void update_inverse_inertia_diagonal(bool recompute);
  void read_impacts();
  void guide_impactors();
  std::vector<ImpactTruth> impacts_;
  std::vector<Vec3> drive_origin_;  // a pushing impactor's position at its first contact
  Vec7 tau_ext_impacts_ = Vec7::Zero();
  std::array<LinkShape, kJoints> shapes_{};
  RobotDescription desc_;
  PlantOptions opt_;
  std::unique_ptr<Bullet> bt_;
  std::vector<Push> pushes_;
  std::array<Mat3, kJoints> principal_{};  // DH frame i -> Bullet link frame (principal axes)
  double time_ = 0;
  Vec7 qdd_ = Vec7::Zero(), tau_friction_ = Vec7::Zero(), tau_ext_pushes_ = Vec7::Zero();
  Vec7 tau_other_contacts_ = Vec7::Zero();
  Vec3 contact_force_ = Vec3::Zero();
  Vec3 impact_force_on_tool_ = Vec3::Zero();  // impactors on link 7 (the tool), on the robot
  // The last delay_cycles + 1 readings (ring buffer); the oldest is reported.
  std::array<Measurement, kMaxSensorDelay + 1> history_{};
  std::size_t next_glitch_ = 0;  // SensorOptions::glitches not yet applied
  // Diagonal of the plant's M^-1 at the last step (Bullet's articulated-body response),
  // for the implicit viscous friction.
  Vec7 inverse_inertia_diagonal_ = Vec7::Zero();
  int history_size_ = 0;
  int history_next_ = 0;
  std::mt19937_64 rng_;
};

}  // namespace lwrctl::sim
