#pragma once
// A clairvoyant bound on collision detection under sensor noise (issue 19; docs/collisions.md,
// "The information bound"): how well ANY detector using the measured q and qd could detect an
// impact by a deadline, given the false-alarm rate the firmware's levels are built for.
//
// The bound's detector knows the impact's onset, its torque's shape and the model (the
// commanded torque and M(q)) exactly: the measurements then differ from the impact-free
// prediction only by the impact's own effect, the velocity deviation dv_k = M(q_k)^-1 S_k
// (S_k: the momentum the impact has added by sample k) and the position deviation
// dq_k = sum_i dv_i dt, in white Gaussian noise (sigma_qd on qd; sigma_q and the encoder's
// quantization, taken as uniform white of variance res^2 / 12, on q). For a known signal in
// white Gaussian noise the log-likelihood ratio is the optimal test, and its
// signal-to-noise ratio is SNR^2 = sum_k |dv_k|^2 / sigma_qd^2 + |dq_k|^2 / (sigma_q^2 +
// res^2 / 12). A detector that must also guess the onset, the shape or the model can only do
// worse: Phi(SNR - z) is an upper bound on its detection probability at the threshold z.
#include <vector>

#include "lwrctl/sim/plant.hpp"

namespace lwrctl::sim {

// The plant's sensors as the bound sees them (SensorOptions' noise, quantization, delay).
struct BoundSensors {
  double q_noise = 0, qd_noise = 0;   // standard deviations, rad and rad/s
  double encoder_counts_per_rev = 0;  // 0: no quantization of q
  int delay_cycles = 0;               // a reading is this many cycles old when it arrives
};

// The impact's deviation so far and each sample's term of SNR^2 (the bound's workspace;
// one per impact, fed step by step from the first contact).
struct BoundTrace {
  Vec7 momentum = Vec7::Zero();  // S_k, N m s
  Vec7 dv = Vec7::Zero();        // rad/s, after the last step
  Vec7 dq = Vec7::Zero();        // rad, after the last step
  std::vector<double> time;      // s, the instant of each sample's state (a step's end)
  std::vector<double> term;      // its term of SNR^2 (+inf if that sensor is exact)
  std::vector<double> term_qd;   // the velocity's part of it
};

// One plant step of dt ending at t_end, in which the impact applied the joint torque tau_ext
// (S_k += tau_ext dt; its sign convention does not matter, the bound is quadratic in S), with
// the inertia M at the step's end: the sample of the state at t_end.
void bound_step(const BoundSensors& s, BoundTrace& tr, double t_end, double dt,
                const Eigen::Matrix<double, 7, 7>& M, const Vec7& tau_ext);

// SNR of the samples a detector has by `deadline`: those of the states up to `deadline`
// minus the sensor delay (a delay of D cycles removes the last D samples). 0 with none.
// velocity_only: the qd samples' part alone (how much the velocity measurement holds).
[[nodiscard]] double bound_snr(const BoundSensors& s, const BoundTrace& tr, double deadline,
                               double dt, bool velocity_only = false);

// The threshold of a test of one signal per cycle at false_alarms_per_hour (the firmware's
// CollisionConfig::false_alarms_per_hour): one-sided, P(N(0,1) > z) = rate dt / 3600 s, as
// the likelihood-ratio test of a known signal is (firmware sigma_multiple() is two-sided:
// P(|N| > z), so it is called with twice the rate).
[[nodiscard]] double bound_threshold(double false_alarms_per_hour, double dt);

// Phi(snr - z): the bound on the probability of detecting the impact by the deadline.
[[nodiscard]] double bound_probability(double snr, double z);

}  // namespace lwrctl::sim
