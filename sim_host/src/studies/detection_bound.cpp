// The clairvoyant detection bound (detection_bound.hpp).
#include "studies/detection_bound.hpp"

#include <cmath>
#include <limits>
#include <numbers>

#include "lwrctl/firmware/collision.hpp"

namespace lwrctl::sim {

namespace {
// |x|^2 / var, +inf for an exact sensor (var 0) that sees a deviation.
double term(double x2, double var) {
  if (var > 0) return x2 / var;
  return x2 > 0 ? std::numeric_limits<double>::infinity() : 0.0;
}
}  // namespace

void bound_step(const BoundSensors& s, BoundTrace& tr, double t_end, double dt,
                const Eigen::Matrix<double, 7, 7>& M, const Vec7& tau_ext) {
  tr.momentum += tau_ext * dt;
  // The velocity deviation the momentum makes (M SPD: Cholesky), then its integral: the
  // plant's semi-implicit step q += qd dt.
  tr.dv = M.llt().solve(tr.momentum);
  tr.dq += tr.dv * dt;
  const double res =
      s.encoder_counts_per_rev > 0 ? 2.0 * std::numbers::pi / s.encoder_counts_per_rev : 0.0;
  const double var_q = s.q_noise * s.q_noise + res * res / 12.0;
  tr.time.push_back(t_end);
  tr.term_qd.push_back(term(tr.dv.squaredNorm(), s.qd_noise * s.qd_noise));
  tr.term.push_back(tr.term_qd.back() + term(tr.dq.squaredNorm(), var_q));
}

double bound_snr(const BoundSensors& s, const BoundTrace& tr, double deadline, double dt,
                 bool velocity_only) {
  // A sample of the state at t arrives at the cycle t + D dt (Plant::measure()'s delay).
  const double last = deadline - static_cast<double>(s.delay_cycles) * dt + 1e-9;
  double snr2 = 0;
  for (std::size_t i = 0; i < tr.time.size() && tr.time[i] <= last; ++i)
    snr2 += (velocity_only ? tr.term_qd : tr.term)[i];
  return std::sqrt(snr2);
}

double bound_threshold(double false_alarms_per_hour, double dt) {
  return firmware::sigma_multiple(2.0 * false_alarms_per_hour, dt, 1);
}

double bound_probability(double snr, double z) {
  if (std::isinf(snr)) return 1.0;
  // Phi(x) = erfc(-x / sqrt 2) / 2.
  return 0.5 * std::erfc(-(snr - z) / std::numbers::sqrt2);
}

}  // namespace lwrctl::sim
