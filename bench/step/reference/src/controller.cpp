// Reference control law (see controller.hpp): eq. 6-11 for the projection chain, eq. 19
// with the command accelerations 23-26, the observer eq. 21. Written for clarity, with
// dynamically sized Eigen and plain inverses.
#include "lwrctl/reference/controller.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace lwrctl::reference {

namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Row {
  const Task* task;
  int task_index;  // index within the level
  int axis;        // 0, 1, 2
  int component;   // row of the 6x7 point Jacobian
};

std::vector<Row> level_rows(const Level& level) {
  std::vector<Row> rows;
  for (std::size_t t = 0; t < level.tasks.size(); ++t) {
    const Task& task = level.tasks[t];
    for (int a : task.axes)
      rows.push_back(Row{&task, static_cast<int>(t), a,
                         task.kind == TaskKind::kOrientation ? 3 + a : a});
  }
  return rows;
}

// Null-space basis of J (eq. 8, J Z^T = 0) and its time derivative.
// Ott: J = [J_a J_b] (J_a = the columns `a`), Z = [-(J_a^-1 J_b)^T, I]; differentiating
// X = J_a^-1 J_b gives Xdot = J_a^-1 (Jdot_b - Jdot_a X). If J_a is ill-conditioned the
// SVD basis (last right singular vectors) is used, with Zdot^T = -J^+ Jdot Z^T.
// Returns true if the SVD basis was used.
bool null_space_basis(const MatrixXd& J, const MatrixXd& Jdot, const std::vector<int>& a,
                      double svd_rcond, MatrixXd& Z, MatrixXd& Zdot) {
  const int n = static_cast<int>(J.cols());
  const int m = static_cast<int>(J.rows());
  const int k = n - m;
  std::vector<int> b;
  for (int j = 0; j < n; ++j)
    if (std::find(a.begin(), a.end(), j) == a.end()) b.push_back(j);
  if (static_cast<int>(a.size()) != m) throw std::invalid_argument("Ott column set: wrong size");
  MatrixXd Ja(m, m), Jb(m, k), Jda(m, m), Jdb(m, k);
  for (int c = 0; c < m; ++c) {
    Ja.col(c) = J.col(a[static_cast<std::size_t>(c)]);
    Jda.col(c) = Jdot.col(a[static_cast<std::size_t>(c)]);
  }
  for (int c = 0; c < k; ++c) {
    Jb.col(c) = J.col(b[static_cast<std::size_t>(c)]);
    Jdb.col(c) = Jdot.col(b[static_cast<std::size_t>(c)]);
  }
  const double rcond = Eigen::PartialPivLU<MatrixXd>(Ja).rcond();
  Z = MatrixXd::Zero(k, n);
  Zdot = MatrixXd::Zero(k, n);
  if (std::isfinite(rcond) && rcond >= svd_rcond) {
    const MatrixXd Ja_inv = Ja.inverse();
    const MatrixXd X = Ja_inv * Jb;
    const MatrixXd Xdot = Ja_inv * (Jdb - Jda * X);
    // Z = [-X^T, I] and Zdot = [-Xdot^T, 0] in the a / b column order.
    for (int c = 0; c < m; ++c) {
      Z.col(a[static_cast<std::size_t>(c)]) = -X.row(c).transpose();
      Zdot.col(a[static_cast<std::size_t>(c)]) = -Xdot.row(c).transpose();
    }
    for (int c = 0; c < k; ++c) Z(c, b[static_cast<std::size_t>(c)]) = 1.0;
    return false;
  }
  Eigen::JacobiSVD<MatrixXd> svd(J, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Z = svd.matrixV().rightCols(k).transpose();
  const MatrixXd J_pinv = J.completeOrthogonalDecomposition().pseudoInverse();
  Zdot = -(J_pinv * Jdot * Z.transpose()).transpose();
  return true;
}

// Smallest pivot of the Cholesky factorization of the SPD matrix A (Remark 4 measure).
double smallest_pivot(const MatrixXd& A) {
  Eigen::LLT<MatrixXd> llt(A);
  if (llt.info() != Eigen::Success) return 0.0;
  const VectorXd d = MatrixXd(llt.matrixL()).diagonal();
  return d.cwiseProduct(d).minCoeff();
}

}  // namespace

Controller::Controller(const Robot& robot, Config config)
    : robot_(robot), cfg_(std::move(config)), dyn_(robot) {
  if (cfg_.levels.empty()) throw std::invalid_argument("at least one main level");
  force_integral_.resize(cfg_.levels.size());
  for (std::size_t i = 0; i < cfg_.levels.size(); ++i)
    force_integral_[i].assign(cfg_.levels[i].tasks.size(), 0.0);
  start(VectorXd::Zero(7), VectorXd::Zero(7));
}

void Controller::start(const VectorXd& q0, const VectorXd& qd0) {
  dyn_.compute(q0, qd0, terms_);
  obs_integral_ = terms_.M * qd0;  // p(0) = M(q0) qd0, r(0) = 0
  obs_r_ = VectorXd::Zero(7);
  obs_b_prev_ = VectorXd::Zero(7);
  obs_have_prev_ = false;
  tau_prev_ = VectorXd::Zero(7);
  have_tau_prev_ = false;
  for (auto& l : force_integral_) std::fill(l.begin(), l.end(), 0.0);
  prev_saturated_ = false;
}

const Output& Controller::step(const VectorXd& q, const VectorXd& qd, const Eigen::Vector3d& f_tip,
                               double dt) {
  dyn_.compute(q, qd, terms_);
  const ModelTerms& m = terms_;
  const MatrixXd Minv = m.M.inverse();
  const VectorXd& r = obs_r_;  // r_{k-1}: the controller uses the previous residual
  const std::size_t levels = cfg_.levels.size();
  out_.svd_basis.assign(levels, false);
  out_.damped.assign(levels, false);

  VectorXd tau = VectorXd::Zero(7);
  MatrixXd Z_prev, Zdot_prev, Jaug, Jaug_dot;
  for (std::size_t i = 0; i < levels; ++i) {
    const Level& level = cfg_.levels[i];
    const std::vector<Row> rows = level_rows(level);
    const int ni = static_cast<int>(rows.size());
    MatrixXd J(ni, 7), Jdot(ni, 7);
    for (int k = 0; k < ni; ++k) {
      const bool tip = rows[static_cast<std::size_t>(k)].task->point == TaskPoint::kToolTip;
      const int c = rows[static_cast<std::size_t>(k)].component;
      J.row(k) = (tip ? m.J_tip : m.J_wrist).row(c);
      Jdot.row(k) = (tip ? m.Jdot_tip : m.Jdot_wrist).row(c);
    }

    // eq. 6: Jbar_1 = J_1, Jbar_i = J_i T_{i-1}, T = Z^T (Z M Z^T)^-1 Z M, and d/dt.
    MatrixXd Jbar = J, Jbar_dot = Jdot;
    if (i > 0) {
      const MatrixXd& Z = Z_prev;
      const MatrixXd& Zd = Zdot_prev;
      const MatrixXd L_inv = (Z * m.M * Z.transpose()).inverse();
      const MatrixXd L_dot =
          Zd * m.M * Z.transpose() + Z * m.Mdot * Z.transpose() + Z * m.M * Zd.transpose();
      const MatrixXd T = Z.transpose() * L_inv * Z * m.M;
      const MatrixXd T_dot = Zd.transpose() * L_inv * Z * m.M -
                             Z.transpose() * L_inv * L_dot * L_inv * Z * m.M +
                             Z.transpose() * L_inv * (Zd * m.M + Z * m.Mdot);
      Jbar = J * T;
      Jbar_dot = Jdot * T + J * T_dot;
    }
    // eq. 7: augmented Jacobian; eq. 8: its null-space basis.
    if (i == 0) {
      Jaug = Jbar;
      Jaug_dot = Jbar_dot;
    } else {
      MatrixXd Jaug_new(Jaug.rows() + ni, 7), Jaug_dot_new(Jaug.rows() + ni, 7);
      Jaug_new << Jaug, Jbar;
      Jaug_dot_new << Jaug_dot, Jbar_dot;
      Jaug = Jaug_new;
      Jaug_dot = Jaug_dot_new;
    }
    out_.svd_basis[i] =
        null_space_basis(Jaug, Jaug_dot, level.ott_columns, cfg_.svd_rcond, Z_prev, Zdot_prev);

    // eq. 4 with bars and eq. 11, with damped least squares near singularities (Remark 4).
    const MatrixXd A = Jbar * Minv * Jbar.transpose();
    const double s = smallest_pivot(A);
    double delta2 = 0.0;
    if (s < cfg_.dls_threshold)
      delta2 = cfg_.dls_max_damping * (1.0 - (s / cfg_.dls_threshold) * (s / cfg_.dls_threshold));
    out_.damped[i] = delta2 > 0.0;
    const MatrixXd Lambda = (A + delta2 * MatrixXd::Identity(ni, ni)).inverse();
    const MatrixXd Jbar_pinv = Minv * Jbar.transpose() * Lambda;
    const VectorXd xd = Jbar * qd;  // measured task velocity

    // Command accelerations, eq. 23-25 (damping on the measured task velocity).
    VectorXd acc(ni);
    for (int k = 0; k < ni; ++k) {
      const Row& row = rows[static_cast<std::size_t>(k)];
      const Task& t = *row.task;
      const int c = row.axis;
      switch (t.kind) {
        case TaskKind::kPosition: {
          const Eigen::Vector3d& x = t.point == TaskPoint::kToolTip ? m.p_tip : m.p_wrist;
          acc(k) = t.xdd_d(c) + t.kp(c) * (t.x_d(c) - x(c)) + t.kd(c) * (t.xd_d(c) - xd(k));
          break;
        }
        case TaskKind::kOrientation: {
          // Vector part of the quaternion of R_d R_e^T, shortest rotation (eta >= 0).
          Eigen::Quaterniond quat(Eigen::Matrix3d(t.R_d * m.R_tip.transpose()));
          if (quat.w() < 0.0) quat.coeffs() *= -1.0;
          acc(k) = t.kp(c) * quat.vec()(c) - t.kd(c) * xd(k);
          break;
        }
        case TaskKind::kForce: {
          const double fe = t.f_d - f_tip(c);
          double& integral = force_integral_[i][static_cast<std::size_t>(row.task_index)];
          if (!prev_saturated_) integral += fe * dt;  // anti-windup: hold while saturated
          integral = std::clamp(integral, -t.integral_limit, t.integral_limit);
          acc(k) = t.kf_p * fe + t.kf_i * integral - t.kf_d * xd(k);
          break;
        }
      }
    }
    if (cfg_.compensation) acc -= Lambda.inverse() * Jbar_pinv.transpose() * r;
    // eq. 19, level i.
    tau += Jbar.transpose() * Lambda * (acc - Jbar_dot * qd);
  }

  // Level r: eq. 6 (i = r), Lambda_r = Z M Z^T, eq. 26 with mu_r = Z C Z^T - Lambda_r dJbar_r/dt Z^T
  // and B_r = Z D Z^T (the damping is defined in joint space, projected).
  {
    const MatrixXd& Z = Z_prev;
    const MatrixXd& Zd = Zdot_prev;
    const MatrixXd Lambda_r = Z * m.M * Z.transpose();
    const MatrixXd Lambda_r_inv = Lambda_r.inverse();
    const MatrixXd Lambda_r_dot =
        Zd * m.M * Z.transpose() + Z * m.Mdot * Z.transpose() + Z * m.M * Zd.transpose();
    const MatrixXd Jbar_r = Lambda_r_inv * Z * m.M;
    const MatrixXd Jbar_r_dot = -Lambda_r_inv * Lambda_r_dot * Lambda_r_inv * Z * m.M +
                                Lambda_r_inv * (Zd * m.M + Z * m.Mdot);
    const VectorXd nu = Jbar_r * qd;
    const MatrixXd mu_r = Z * m.C * Z.transpose() - Lambda_r * Jbar_r_dot * Z.transpose();
    const MatrixXd B_r = Z * cfg_.D_null.asDiagonal() * Z.transpose();
    const VectorXd q_err = cfg_.q_d - q;
    // Gain shaping: with the generalised eigenvectors V of (G, Lambda_r), V^T Lambda_r V = I
    // and V^T G V = diag(gamma), the impedance acts on the floored inertia Lambda_d =
    // V^-T diag(max(1, gamma)) V^-1, i.e. Lambda_d^-1 = V diag(1 / max(1, gamma)) V^T.
    const MatrixXd K_r = Z * cfg_.K_null.asDiagonal() * Z.transpose();
    const MatrixXd G =
        (dt / cfg_.loop_damping_bound) * B_r + (dt * dt / cfg_.loop_stiffness_bound) * K_r;
    Eigen::GeneralizedSelfAdjointEigenSolver<MatrixXd> ges(G, Lambda_r);
    const MatrixXd& V = ges.eigenvectors();
    const VectorXd floor_inv = ges.eigenvalues().cwiseMax(1.0).cwiseInverse();
    const MatrixXd Lambda_d_inv = V * floor_inv.asDiagonal() * V.transpose();
    const VectorXd nu_dot_c = -Lambda_r_inv * (mu_r * nu) +
                              Lambda_d_inv * (Z * cfg_.K_null.asDiagonal() * q_err - B_r * nu);
    tau += Jbar_r.transpose() * Lambda_r * (nu_dot_c - Jbar_r_dot * qd);
  }

  // eq. 19: + J_f^T f_f + C qd + g.
  const MatrixXd J_f = m.J_tip.topRows(3);
  const Eigen::Vector3d f_f = f_tip.cwiseProduct(cfg_.contact_force_axes);
  tau += J_f.transpose() * f_f;
  tau += m.C * qd + m.g;

  out_.tau_command = tau;
  out_.tau = tau;
  out_.saturated = false;
  for (int j = 0; j < 7; ++j) {
    const double lim = cfg_.torque_scale * robot_.tau_max(j);
    if (std::abs(tau(j)) > lim) {
      out_.tau(j) = std::copysign(lim, tau(j));
      out_.saturated = true;
    }
  }
  prev_saturated_ = out_.saturated;

  // Observer, eq. 21: I_k = I_{k-1} + int (tau + b + r) dt over [t_{k-1}, t_k] with the
  // state terms b = C^T qd - g - J_f^T f_f, then r_k = K (p_k - I_k), p = M qd.
  VectorXd b = m.C.transpose() * qd - m.g;
  b -= J_f.transpose() * f_f;
  const VectorXd p = m.M * qd;
  VectorXd tau_int = out_.tau;  // first cycle after start(): no torque held before
  if (have_tau_prev_) {
    if (cfg_.held_torque)
      tau_int = tau_prev_;  // zero-order hold: tau_{k-1} acted over the whole interval
    else if (cfg_.trapezoid)
      tau_int = 0.5 * (out_.tau + tau_prev_);  // eq. (II) of the reply as printed
  }
  if (!cfg_.trapezoid) {
    // Euler, reply to reviewers Algorithm 1: r_{k-1} in the integrand.
    obs_integral_ += (tau_int + b + obs_r_) * dt;
    obs_r_ = cfg_.K_obs.cwiseProduct(p - obs_integral_);
  } else {
    // Trapezoid on b and r: I_k = I_{k-1} + (tau_int + (b_k + b_{k-1})/2 + (r_k + r_{k-1})/2) dt
    // with r_k = K (p_k - I_k), solved for r_k. The first cycle uses b_{k-1} = b_k.
    const VectorXd b_prev = obs_have_prev_ ? obs_b_prev_ : b;
    const VectorXd partial = obs_integral_ + (tau_int + 0.5 * (b + b_prev) + 0.5 * obs_r_) * dt;
    const VectorXd denom = VectorXd::Ones(7) + cfg_.K_obs * (dt / 2.0);
    const VectorXd r_new = cfg_.K_obs.cwiseProduct(p - partial).cwiseQuotient(denom);
    obs_integral_ = partial + r_new * (dt / 2.0);
    obs_r_ = r_new;
  }
  obs_b_prev_ = b;
  obs_have_prev_ = true;
  tau_prev_ = out_.tau;
  have_tau_prev_ = true;
  out_.residual = obs_r_;
  return out_;
}

}  // namespace lwrctl::reference
