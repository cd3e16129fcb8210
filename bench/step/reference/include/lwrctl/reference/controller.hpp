#pragma once
// Independent reference implementation of the controller-observer of Karami et al.
// (2019), written the way a typical ROS user would: Orocos KDL for kinematics and
// dynamics (chains built at run time from model/lwr4.json), dynamically sized Eigen,
// plain inverses. It exists to check the firmware's torques (bench/step tests) and
// to measure what the fixed-size firmware gains (lwrctl_bench_step).
//
// It deliberately shares no code with firmware/ or the model (model/include, model/gen);
// only the parameter file and its reader (lwrctl_model_file, model/file/). Same equations,
// same task definitions, same null-space basis choice (Ott columns with an SVD fallback),
// same damping definition, same DLS formula and the same torque saturation, written from
// the paper and docs/controller.md. Not covered (not needed in the nominal regime):
// the input guard, joint monitoring and the section 5.4 fallback.
//
// Host code: allocates, throws on configuration errors.
#include <Eigen/Dense>
#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacdotsolver.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <memory>
#include <string>
#include <vector>

namespace lwrctl::reference {

// The arm as KDL sees it, built from the parameter file.
struct Robot {
  KDL::Chain tip_chain;    // 7 revolute DH segments + a fixed segment to the tool tip
  KDL::Chain wrist_chain;  // the first 5 segments: ends at the origin of DH frame 5
  Eigen::VectorXd q_min, q_max, qd_max, tau_max;  // rad, rad/s, N m
  Eigen::Vector3d gravity;                        // m/s^2, base frame
};

// Reads model/lwr4.json (standard DH, com and inertia about the com in DH frame i) with
// lwrctl_model_file; throws std::runtime_error on a malformed file.
[[nodiscard]] Robot load_robot(const std::string& json_path);

// Everything the control law needs at one state, from KDL.
struct ModelTerms {
  Eigen::MatrixXd M, C, Mdot;  // 7x7; C is the Christoffel matrix, Mdot = C + C^T
  Eigen::VectorXd g;           // gravity torque
  Eigen::MatrixXd J_tip, Jdot_tip, J_wrist, Jdot_wrist;  // 6x7 geometric, base frame
  Eigen::Vector3d p_tip, p_wrist;
  Eigen::Matrix3d R_tip;
};

class Dynamics {
 public:
  explicit Dynamics(const Robot& robot);
  // M, C, g, Jacobians and their derivatives at (q, qd).
  void compute(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, ModelTerms& out);
  // KDL's Coriolis vector c(q, v) = C(q, v) v.
  [[nodiscard]] Eigen::VectorXd coriolis_vector(const Eigen::VectorXd& q, const Eigen::VectorXd& v);
  // The Christoffel matrix by polarization of c: c is quadratic in v, so column j of
  // C(q, qd) is (c(qd + e_j) - c(qd - e_j)) / 4 (14 KDL calls).
  [[nodiscard]] Eigen::MatrixXd coriolis_matrix(const Eigen::VectorXd& q, const Eigen::VectorXd& qd);

 private:
  KDL::ChainDynParam dyn_;
  KDL::ChainFkSolverPos_recursive fk_tip_, fk_wrist_;
  KDL::ChainJntToJacSolver jac_tip_, jac_wrist_;
  KDL::ChainJntToJacDotSolver jacdot_tip_, jacdot_wrist_;
};

enum class TaskKind { kPosition, kForce, kOrientation };
enum class TaskPoint { kToolTip, kWrist };

// One task: rows `axes` (0, 1, 2 = base x, y, z) of the point's linear Jacobian
// (position, force) or all three angular rows (orientation).
struct Task {
  TaskKind kind = TaskKind::kPosition;
  TaskPoint point = TaskPoint::kToolTip;
  std::vector<int> axes;
  Eigen::Vector3d kp = Eigen::Vector3d::Zero(), kd = Eigen::Vector3d::Zero();  // eq. 24, 25
  double kf_p = 0, kf_i = 0, kf_d = 0, integral_limit = 0;                       // eq. 23
  Eigen::Vector3d x_d = Eigen::Vector3d::Zero(), xd_d = Eigen::Vector3d::Zero(),
                  xdd_d = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_d = Eigen::Matrix3d::Identity();
  double f_d = 0;  // force the robot applies to the environment [N]
};

struct Level {
  std::vector<Task> tasks;
  // Ott partition of J_aug of this level: the joints (0-based) of the square block J_a.
  std::vector<int> ott_columns;
};

struct Config {
  std::vector<Level> levels;  // main levels 1 .. r-1; level r is the null-space compliance
  Eigen::VectorXd q_d, K_null, D_null;  // eq. 26: K_r,p = diag(K), B_r = Z diag(D) Z^T
  // The firmware's gain shaping of the sampled null-space loop (its config.hpp, limits):
  // every null-space mode of inertia m keeps dt b / m / loop_damping_bound +
  // dt^2 k / m / loop_stiffness_bound <= 1, by a floor on the inertia the gains act on.
  double loop_damping_bound = 0.30, loop_stiffness_bound = 0.03;
  Eigen::VectorXd K_obs;                // eq. 21 (diagonal)
  bool trapezoid = true;                // observer discretization (else Euler, Algorithm 1)
  // Torque integrated by the observer over [t_{k-1}, t_k]: true = tau_{k-1}, the torque held
  // on the arm during that interval; false = Algorithm 1 literally (tau_k for Euler,
  // (tau_k + tau_{k-1}) / 2 for the trapezoid). The first cycle after start() uses tau_k.
  bool held_torque = true;
  bool compensation = true;             // -Lambda^-1 Jbar^#T r in eq. 23-25
  double svd_rcond = 1e-3;              // Ott partition used while rcond(J_a) >= this
  double dls_threshold = 1e-3, dls_max_damping = 1e-3;  // Remark 4
  double torque_scale = 1.0;
  // Per base axis: 1 if the measured tip force along it is intentional (J_f^T f_f in
  // eq. 19 and its removal in eq. 21), 0 if it is accidental (estimated by r).
  Eigen::Vector3d contact_force_axes = Eigen::Vector3d::Zero();
};

struct Output {
  Eigen::VectorXd tau;          // saturated
  Eigen::VectorXd tau_command;  // before saturation
  Eigen::VectorXd residual;     // r_k
  std::vector<bool> svd_basis;  // per main level
  std::vector<bool> damped;     // per main level
  bool saturated = false;
};

class Controller {
 public:
  Controller(const Robot& robot, Config config);
  // p(0) = M(q0) qd0, r(0) = 0, force integrals 0.
  void start(const Eigen::VectorXd& q0, const Eigen::VectorXd& qd0);
  // One cycle: eq. 19 with 23-26, then the observer (eq. 21) with the applied torque.
  const Output& step(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                     const Eigen::Vector3d& f_tip, double dt);
  [[nodiscard]] const ModelTerms& terms() const { return terms_; }

 private:
  const Robot& robot_;
  Config cfg_;
  Dynamics dyn_;
  ModelTerms terms_;
  Output out_;
  Eigen::VectorXd obs_integral_, obs_r_, obs_b_prev_, tau_prev_;
  bool obs_have_prev_ = false;
  bool have_tau_prev_ = false;
  std::vector<std::vector<double>> force_integral_;  // [level][task]
  bool prev_saturated_ = false;
};

}  // namespace lwrctl::reference
