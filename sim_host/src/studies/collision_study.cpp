// The randomized collision study of issue 12 (collision_study.hpp, docs/collisions.md).
#include "lwrctl/sim/collision_study.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <numbers>
#include <random>
#include <sstream>
#include <vector>

#include "lwrctl/firmware/collision.hpp"
#include "lwrctl/model/lwr4.hpp"
#include "plant/ground_truth.hpp"
#include "record/replay.hpp"
#include "report/output.hpp"
#include "runs/closed_loop.hpp"
#include "runs/parallel.hpp"
#include "runs/setup.hpp"
#include "studies/detection_bound.hpp"

namespace lwrctl::sim {
namespace {

namespace fw = lwrctl::firmware;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// First-order filter with the detection observer's discrete pole (trapezoid, observer.hpp):
// the ground truth seen through the same dynamics as r_det, for a like-for-like comparison.
struct TruthFilter {
  double pole = 0, gain = 0;
  Vec7 tau = Vec7::Zero();
  Vec3 force = Vec3::Zero();
  explicit TruthFilter(double K, double dt)
      : pole((1 - 0.5 * K * dt) / (1 + 0.5 * K * dt)), gain(1 - pole) {}
  void update(const Vec7& r_true, const Vec3& f) {
    tau = pole * tau + gain * r_true;
    force = pole * force + gain * f;
  }
};

// What one run yields (the study's per-impact record).
struct RunFigures {
  // ground truth
  bool contact = false;
  double first_contact = -1;  // s
  int true_link = 0;
  int links_touched = 0;
  double peak_force = 0;    // N
  double contact_time = 0;  // s in contact (sum of contact steps)
  double impulse = 0;       // N s
  double torque_peak = 0;   // N m, largest true |tau_ext,j| of the impact over the joints
  double over20_time = 0;   // s with a contact force above 20 N
  // The start of the first step whose contact force exceeds 20 N (issue 19's "impacts
  // reaching 20 N ... detected within 5 ms" counts from there); -1: never.
  double t20 = -1;
  // The reports of the 5 ms after t20 (the window the goal allows): the largest ratio of
  // |r_hp,j| to its impact level and of |r_det,j| to its collision level over the joints,
  // the joint of the larger, and the same ratio of the true torque through the filters
  // (which gate a miss fails, and by how much).
  double gate_hp = 0, gate_up = 0, gate_truth = 0;
  int gate_joint = 0;
  // The same truth ratio against the levels without their noise term (s = 0) and with half
  // of it (s = 0.5): how much of a miss under sensor noise the noise term explains
  // (issue 19); and the noise term's share of the impact level on the gate joint.
  double gate_truth_nonoise = 0, gate_truth_halfnoise = 0, gate_noise_share = 0;
  // Before any impactor contact and after the pipeline's blanking: the largest |r_hp,j| /
  // impact level and |r_det,j| / collision level per joint (the levels' headroom in free
  // motion and under the pushes; above 1 a collision-class cycle).
  Vec7 pre_hp = Vec7::Zero(), pre_up = Vec7::Zero();
  // the pipeline
  long collision_cycles = 0, contact_cycles = 0;
  long alarms_before_contact = 0;  // collision-class cycles before the first contact
  double detect_time = -1;
  int detect_link = 0;  // the link reported at the detection (the rule: no fit yet)
  // The fit nearest the force's peak (see on_step): link, stated alternative, the age of
  // the torque it explains and the time from the detection to its report.
  int peak_link = 0;
  int peak_ambiguous = 0;
  bool peak_fitted = false;
  double fit_age = -1, fit_latency = -1;  // s
  int rule_link_on_truth = 0;  // the isolation rule applied to the (filtered) true torque
  double force_error = -1;     // |F_hat - F_true| / |F_true| at the filtered truth's peak
  double point_error = -1;     // m
  double filtered_peak = 0;
  double t_filtered_peak = -1;
  bool reacted = false;
  double max_speed = 0;  // rad/s, largest joint speed seen
  // Cycles in which the true accidental torque (GroundTruth: pushes, contacts on the
  // links, the tool's force off the force-task axes), seen through the detection's own
  // filters (K_det, then the high pass at w_c), crosses this cycle's collision levels.
  long truth_collision_cycles = 0;
  // Collision-class cycles before any impactor contact and without a crossing of the
  // true accidental torque in the 50 ms up to them: false alarms.
  long false_alarm_cycles = 0;
  // Of those, the cycles in which a link is in true contact (the platform: a link struck
  // it), and the smallest and largest ratio of that true torque through the filters to
  // the levels in them (the model error makes up the rest of r).
  long false_alarm_cycles_in_contact = 0;
  double false_alarm_truth_min = -1, false_alarm_truth_max = -1;
  double link_contact_peak = 0;  // N m, largest |tau| of contacts on links 1-7 (not the tool)
  // The impact's true torque through the detection's filters (K_det; r_hp's high pass)
  // against this cycle's levels: the largest ratio to them after the first contact, and
  // the first time it exceeds kSeenRatio (the impacts the levels are built to see).
  double level_ratio = 0;
  double seen_time = -1;  // s
  // Cycles in the safe hold, held torque or fault: in the first 50 ms (the start, inside
  // the pipeline's blanking), between then and the first contact (the run's figures then
  // do not measure the pipeline: the sensor model rejected, the input guard) and after the
  // contact (the arm struck past its velocity limits: the input guard's answer).
  bool hold_startup = false, hold_before = false, hold_after = false;
  double safe_hold_last = -1;    // s, the last such cycle
  double first_hold_after = -1;  // s, the first such cycle after the contact
  // The clairvoyant bound (detection_bound.hpp) with noisy qd: the SNR of the impact's
  // velocity and position deviation in the samples a detector has 5 ms and 10 ms after t20,
  // its velocity samples' part alone at 5 ms, and the threshold z of one test per cycle at
  // the levels' false-alarm rate; -1: not computed (exact qd or no t20).
  double snr_bound_5ms = -1, snr_bound_10ms = -1, snr_bound_5ms_qd = -1, bound_z = -1;
};

// An impact whose true torque, through the detection's filters, exceeds the levels' model
// part by this factor (it covers the model error their margins are for) plus twice their
// noise part is one the design promises to detect (on_step(): "seen").
constexpr double kSeenRatio = 1.5;

class StudySink final : public StepSink {
 public:
  StudySink(const fw::CollisionConfig& cc, double dt, std::ostream* csv, GroundTruth& truth,
            const PlantOptions& po)
      : cc_(cc),
        filt_(cc.detection_gain, dt),
        csv_(csv),
        all_(cc.detection_gain, dt),
        truth_(truth),
        low_gain_(cc.impact_corner * dt / (1.0 + cc.impact_corner * dt)),
        bound_on_(po.sensor.qd_noise > 0),
        bound_sensors_{po.sensor.q_noise, po.sensor.qd_noise, po.sensor.encoder_counts_per_rev,
                       po.sensor.delay_cycles},
        // The plant's M: the model's scaled by the run's mass error (every link's mass and
        // inertia x mass_scale; the model has no rotor inertias, so M scales with them).
        mass_scale_(po.mismatch.mass_scale),
        mp_(model::nominal_params()) {
    if (bound_on_) f_.bound_z = bound_threshold(cc.false_alarms_per_hour, dt);
  }
  bool on_step(long /*k*/, double t, const Measurement& m, const ControllerReply& out,
               const Plant& plant) override {
    const fw::CollisionReport& c = out.collision;
    const bool has_imp = !plant.impacts().empty();
    const ImpactTruth* tr = has_imp ? &plant.impacts()[0] : nullptr;
    const bool contacted_before = f_.contact;  // before this cycle's step
    f_.max_speed = std::max(f_.max_speed, m.qd.cwiseAbs().maxCoeff());
    {
      // The levels of this cycle's report against the truth up to t (as filt_ below).
      const Vec7 hp = all_.tau - all_low_;
      bool over = false;
      double share = 0;  // the truth's largest ratio to this cycle's levels
      for (int j = 0; j < 7; ++j) {
        over =
            over || std::abs(hp(j)) > c.impact_level(j) || std::abs(all_.tau(j)) > c.upper_level(j);
        if (c.impact_level(j) > 0 && c.upper_level(j) > 0)
          share = std::max({share, std::abs(hp(j)) / c.impact_level(j),
                            std::abs(all_.tau(j)) / c.upper_level(j)});
      }
      if (over && c.impact_level.norm() > 0) {  // (no levels: the pipeline is off)
        ++f_.truth_collision_cycles;
        last_over_ = t;
      }
      if (c.contact_class == fw::ContactClass::kCollision && !contacted_before &&
          !(last_over_ >= 0 && t - last_over_ <= 0.05)) {
        ++f_.false_alarm_cycles;
        if (plant.tau_other_contacts().cwiseAbs().maxCoeff() > 0) {
          ++f_.false_alarm_cycles_in_contact;
          f_.false_alarm_truth_min =
              f_.false_alarm_truth_min < 0 ? share : std::min(f_.false_alarm_truth_min, share);
          f_.false_alarm_truth_max = std::max(f_.false_alarm_truth_max, share);
        }
      }
      all_.update(-truth_.update(plant).tau_ext, Vec3::Zero());
      all_low_ += low_gain_ * (all_.tau - all_low_);
    }
    f_.link_contact_peak =
        std::max(f_.link_contact_peak, plant.tau_other_contacts().cwiseAbs().maxCoeff());
    if (c.contact_class == fw::ContactClass::kCollision) {
      ++f_.collision_cycles;
      if (!contacted_before) ++f_.alarms_before_contact;
    } else if (c.contact_class == fw::ContactClass::kContact) {
      ++f_.contact_cycles;
    }
    if (c.reacting) f_.reacted = true;
    if (out.mode == fw::Mode::kSafeHold || out.mode == fw::Mode::kHoldTorque ||
        out.mode == fw::Mode::kFault) {
      (t < 0.05 ? f_.hold_startup : contacted_before ? f_.hold_after : f_.hold_before) = true;
      if (contacted_before && t >= 0.05 && f_.first_hold_after < 0) f_.first_hold_after = t;
      f_.safe_hold_last = t;
    }
    // The controller's report at cycle k is on the measurement at t, i.e. the truth of
    // the steps up to t: filt_ before this step's update.
    if (contacted_before && c.impact_level.norm() > 0) {
      const Vec7 hp = filt_.tau - filt_low_;
      double ratio = 0;
      for (int j = 0; j < 7; ++j)
        ratio = std::max({ratio, std::abs(hp(j)) / c.impact_level(j),
                          std::abs(filt_.tau(j)) / c.upper_level(j)});
      f_.level_ratio = std::max(f_.level_ratio, ratio);
      // Seen: kSeenRatio x the levels' model part (their margins are for the model error)
      // plus twice their noise part z sigma (the noise can take as much away as the level
      // adds), at the pose as the controller scales it (collision.hpp noise_pose_scale(),
      // on the measured q). With exact sensors: kSeenRatio x the levels.
      Vec7 s = Vec7::Ones();
      if (cc_.noise_row_bound.norm() > 0) {
        model::update_dynamics(mp_, mw_, m.q, Vec7::Zero());
        s = fw::noise_pose_scale(cc_, mw_.M);
      }
      bool seen = false;
      for (int j = 0; j < 7; ++j) {
        const double nh = cc_.noise_sigmas * s(j) * cc_.impact_noise(j),
                     nu = cc_.noise_sigmas * s(j) * cc_.residual_noise(j);
        seen = seen || std::abs(hp(j)) > kSeenRatio * (c.impact_level(j) - nh) + 2.0 * nh ||
               std::abs(filt_.tau(j)) > kSeenRatio * (c.upper_level(j) - nu) + 2.0 * nu;
      }
      if (seen && f_.seen_time < 0) f_.seen_time = t;
    }
    if (!contacted_before && t > cc_.startup_blanking + 1e-9 && c.impact_level.norm() > 0) {
      f_.pre_hp = f_.pre_hp.cwiseMax(c.impact_residual.cwiseAbs().cwiseQuotient(c.impact_level));
      f_.pre_up = f_.pre_up.cwiseMax(c.residual.cwiseAbs().cwiseQuotient(c.upper_level));
    }
    if (f_.t20 >= 0 && t > f_.t20 && t <= f_.t20 + 5e-3 + 1e-9 && c.impact_level.norm() > 0) {
      const Vec7 hp = filt_.tau - filt_low_;
      for (int j = 0; j < 7; ++j) {
        const double h = std::abs(c.impact_residual(j)) / c.impact_level(j),
                     u = std::abs(c.residual(j)) / c.upper_level(j);
        if (std::max(h, u) > std::max(f_.gate_hp, f_.gate_up)) f_.gate_joint = j + 1;
        f_.gate_hp = std::max(f_.gate_hp, h);
        f_.gate_up = std::max(f_.gate_up, u);
        f_.gate_truth = std::max({f_.gate_truth, std::abs(hp(j)) / c.impact_level(j),
                                  std::abs(filt_.tau(j)) / c.upper_level(j)});
        const double nh = cc_.noise_sigmas * cc_.impact_noise(j),
                     nu = cc_.noise_sigmas * cc_.residual_noise(j);
        for (const double sc : {0.0, 0.5}) {
          if (cc_.noise_row_bound.norm() > 0)
            break;  // (the noise term at the pose: not known here)
          double& g = sc == 0.0 ? f_.gate_truth_nonoise : f_.gate_truth_halfnoise;
          g = std::max({g, std::abs(hp(j)) / (c.impact_level(j) - (1.0 - sc) * nh),
                        std::abs(filt_.tau(j)) / (c.upper_level(j) - (1.0 - sc) * nu)});
        }
        if (j + 1 == f_.gate_joint) f_.gate_noise_share = nh / c.impact_level(j);
      }
    }
    if (contacted_before && f_.detect_time < 0 && c.contact_class == fw::ContactClass::kCollision) {
      f_.detect_time = t;
      f_.detect_link = c.link;
      f_.rule_link_on_truth =
          fw::isolate_link(filt_.tau, cc_.isolation_level, cc_.isolation_fraction);
    }
    // The truth up to t, for the fits: each explains the collision torque of fit_age
    // ago, so it is compared with the truth of then.
    hist_force_.push_back(filt_.force);
    hist_point_.push_back(last_point_);
    if (contacted_before && filt_.force.norm() > f_.filtered_peak && t - f_.first_contact < 0.1) {
      f_.filtered_peak = filt_.force.norm();
      f_.t_filtered_peak = t;
    }
    // Isolation and identification: of the fits reported within 0.1 s of the first
    // contact, the one whose torque is from the instant nearest the force's peak (the
    // largest filtered true force then).
    if (contacted_before && f_.detect_time >= 0 && c.fitted && t - f_.first_contact < 0.1) {
      const auto back = static_cast<std::size_t>(std::lround(c.fit_age / plant.dt()));
      const std::size_t now = hist_force_.size() - 1;
      if (back <= now) {
        const Vec3& F = hist_force_[now - back];
        if (F.norm() > fit_truth_force_ && F.norm() > 0.0) {
          fit_truth_force_ = F.norm();
          f_.force_error = (c.force - F).norm() / F.norm();
          f_.point_error = (c.point - hist_point_[now - back]).norm();
          f_.peak_link = c.link;
          f_.peak_ambiguous = c.ambiguous_link;
          f_.peak_fitted = true;
          f_.fit_age = c.fit_age;
          f_.fit_latency = t - f_.detect_time;
        }
      }
    }
    if (csv_) {
      std::ostream& o = *csv_;
      o << t << ',' << static_cast<int>(c.contact_class) << ',' << (c.impact ? 1 : 0) << ','
        << (c.reacting ? 1 : 0) << ',' << static_cast<int>(out.mode) << ','
        << static_cast<int>(c.link) << ',' << c.force.norm();
      auto v7 = [&](const Vec7& v) {
        for (int j = 0; j < 7; ++j) o << ',' << v(j);
      };
      v7(c.residual);
      v7(c.impact_residual);
      v7(c.lower_level);
      v7(c.upper_level);
      v7(c.impact_level);
      v7(filt_.tau);
      o << ',' << (tr && tr->contact ? 1 : 0) << ',' << (tr ? tr->link : 0) << ','
        << (tr ? tr->force.norm() : 0.0) << ',' << filt_.force.norm() << '\n';
    }
    // This cycle's step (t -> t + dt).
    if (tr) {
      // What r can see of the impact (ground_truth.hpp: less the intentional contact force
      // share of an impactor on the tool along the force task's axes, eq. 1).
      filt_.update(-truth_.last().tau_ext_impacts_seen, tr->force);
      filt_low_ += low_gain_ * (filt_.tau - filt_low_);
      f_.torque_peak = std::max(f_.torque_peak, plant.tau_ext_impacts().cwiseAbs().maxCoeff());
      if (tr->contact) {
        last_point_ = tr->point;
        f_.contact_time += plant.dt();
        if (tr->force.norm() > 20.0) {
          f_.over20_time += plant.dt();
          if (f_.t20 < 0) f_.t20 = t;
        }
      }
      if (f_.first_contact < 0 && tr->first_time >= 0) {
        f_.contact = true;
        // The start of the first step with a contact (the contact began within it): the
        // delay counts from there, so it includes up to one period before the contact.
        f_.first_contact = tr->first_time - plant.dt();
        f_.true_link = tr->first_link;
      }
      f_.peak_force = tr->peak_force;
      f_.impulse = tr->impulse.norm();
      f_.links_touched = tr->links_touched;
    }
    // The bound's samples (the state after this step, at t + dt), from the first contact's
    // step on; the last one any of its deadlines can use is the state at t20 + 10 ms.
    if (tr && bound_on_ && f_.contact && !(f_.t20 >= 0 && t + plant.dt() > f_.t20 + 10e-3 + 1e-9)) {
      model::update_dynamics(mp_, mw_, plant.q(), plant.qd());
      bound_step(bound_sensors_, bound_trace_, t + plant.dt(), plant.dt(), mass_scale_ * mw_.M,
                 plant.tau_ext_impacts());
      dt_ = plant.dt();
    }
    return true;
  }
  [[nodiscard]] RunFigures figures() const {
    RunFigures f = f_;
    if (bound_on_ && f.t20 >= 0) {
      f.snr_bound_5ms = bound_snr(bound_sensors_, bound_trace_, f.t20 + 5e-3, dt_);
      f.snr_bound_10ms = bound_snr(bound_sensors_, bound_trace_, f.t20 + 10e-3, dt_);
      f.snr_bound_5ms_qd = bound_snr(bound_sensors_, bound_trace_, f.t20 + 5e-3, dt_, true);
    }
    return f;
  }

 private:
  fw::CollisionConfig cc_;
  TruthFilter filt_;
  std::ostream* csv_;
  RunFigures f_;
  Vec3 last_point_ = Vec3::Zero();
  double last_over_ = -1, fit_truth_force_ = 0;
  std::vector<Vec3> hist_force_, hist_point_;
  TruthFilter all_;  // the whole accidental torque through K_det
  Vec7 all_low_ = Vec7::Zero();
  Vec7 filt_low_ = Vec7::Zero();  // the low pass of r_hp on filt_.tau
  GroundTruth& truth_;
  double low_gain_;
  bool bound_on_;
  BoundSensors bound_sensors_;
  BoundTrace bound_trace_;
  double mass_scale_, dt_ = 0;
  model::Params mp_;
  model::Workspace mw_{};
};

json to_json(const RunFigures& f) {
  return {{"contact", f.contact},
          {"first_contact", f.first_contact},
          {"true_link", f.true_link},
          {"links_touched", f.links_touched},
          {"peak_force", f.peak_force},
          {"contact_time", f.contact_time},
          {"impulse", f.impulse},
          {"torque_peak", f.torque_peak},
          {"over20_ms", 1e3 * f.over20_time},
          {"t20", f.t20},
          {"rise20_ms", f.t20 >= 0 ? json(1e3 * (f.t20 - f.first_contact)) : json()},
          {"delay_from20_ms",
           f.t20 >= 0 && f.detect_time >= 0 ? json(1e3 * (f.detect_time - f.t20)) : json()},
          {"gate_hp_5ms", f.gate_hp},
          {"gate_upper_5ms", f.gate_up},
          {"gate_truth_5ms", f.gate_truth},
          {"gate_joint", f.gate_joint},
          {"gate_truth_nonoise_5ms", f.gate_truth_nonoise},
          {"gate_truth_halfnoise_5ms", f.gate_truth_halfnoise},
          {"gate_noise_share", f.gate_noise_share},
          {"snr_bound_5ms", f.snr_bound_5ms >= 0 ? json(f.snr_bound_5ms) : json()},
          {"snr_bound_10ms", f.snr_bound_10ms >= 0 ? json(f.snr_bound_10ms) : json()},
          {"snr_bound_5ms_qd", f.snr_bound_5ms_qd >= 0 ? json(f.snr_bound_5ms_qd) : json()},
          {"bound_z", f.bound_z >= 0 ? json(f.bound_z) : json()},
          {"pre_hp", std::vector<double>(f.pre_hp.data(), f.pre_hp.data() + 7)},
          {"pre_up", std::vector<double>(f.pre_up.data(), f.pre_up.data() + 7)},
          {"collision_cycles", f.collision_cycles},
          {"contact_cycles", f.contact_cycles},
          {"alarms_before_contact", f.alarms_before_contact},
          {"detected", f.detect_time >= 0},
          {"delay_ms", f.detect_time >= 0 ? json(1e3 * (f.detect_time - f.first_contact)) : json()},
          {"detect_link", f.detect_link},
          {"peak_link", f.peak_link},
          {"peak_ambiguous_link", f.peak_ambiguous},
          {"peak_fitted", f.peak_fitted},
          {"fit_age_ms", 1e3 * f.fit_age},
          {"fit_latency_ms", 1e3 * f.fit_latency},
          {"rule_link_on_truth", f.rule_link_on_truth},
          {"force_error", f.force_error >= 0 ? json(f.force_error) : json()},
          {"point_error", f.point_error >= 0 ? json(f.point_error) : json()},
          {"filtered_peak", f.filtered_peak},
          {"reacted", f.reacted},
          {"max_speed", f.max_speed},
          {"truth_collision_cycles", f.truth_collision_cycles},
          {"false_alarm_cycles", f.false_alarm_cycles},
          {"level_ratio", f.level_ratio},
          {"hold_startup", f.hold_startup},
          {"hold_before_contact", f.hold_before},
          {"hold_after_contact", f.hold_after},
          {"safe_hold_last", f.safe_hold_last},
          {"seen_delay_ms", f.seen_time >= 0 && f.detect_time >= 0
                                ? json(1e3 * (f.detect_time - f.seen_time))
                                : json()}};
}

const char* kCsvHeader =
    "t,class,impact,reacting,mode,link,force_hat,"
    "r1,r2,r3,r4,r5,r6,r7,hp1,hp2,hp3,hp4,hp5,hp6,hp7,"
    "lo1,lo2,lo3,lo4,lo5,lo6,lo7,up1,up2,up3,up4,up5,up6,up7,"
    "im1,im2,im3,im4,im5,im6,im7,rt1,rt2,rt3,rt4,rt5,rt6,rt7,"
    "truth_contact,truth_link,truth_force,truth_force_filtered\n";

// The study's sink, then the replay's recorder (issue 22) on the same cycle's truth.
class ReplayTee final : public StepSink {
 public:
  ReplayTee(StepSink& inner, ReplayRecorder& rec, const GroundTruth& truth)
      : inner_(inner), rec_(rec), truth_(truth) {}
  bool on_step(long k, double t, const Measurement& m, const ControllerReply& out,
               const Plant& plant) override {
    const bool go_on = inner_.on_step(k, t, m, out, plant);  // updates truth_
    rec_.on_step(k, t, m, out, truth_.last(), plant);
    return go_on;
  }

 private:
  StepSink& inner_;
  ReplayRecorder& rec_;
  const GroundTruth& truth_;
};

// One closed-loop run of `sc` (its plant options, impactors and collision settings);
// with replay_file also its replay (a run the study keeps, next to its CSV).
RunFigures run_one(const Scenario& sc, std::ostream* csv,
                   const std::filesystem::path& replay_file = {}) {
  RunOptions ro;
  ro.plots = false;
  ro.progress = false;
  const RunPlan plan = plan_run(sc, ro);
  const RobotDescription desc = load_robot(sc);
  const PlantOptions po = plant_options(sc, desc, plan.dt);
  Plant plant(desc, po);
  plant.reset(sc.q0, sc.qd0);
  plant.set_pushes(sc.pushes);
  ControllerSetup ctl = make_controller(sc, ro, plan.dt);
  const Measurement first = plant.measure();
  start_controller(sc, *ctl.transport, first, plan.dt);
  fw::CollisionConfig cc{};  // the levels the controller runs with (setup.cpp: defaults)
  cc.velocity_window = sc.collision.velocity_window;  // z over its signals too
  // and their noise terms (setup.cpp: the same call; the isolation rule's base level stays
  // that of the truth, which has no noise).
  if (sc.collision.noise_levels) (void)scenario_noise_levels(sc, cc, ctl.q_d, plan.dt);
  GroundTruth truth(desc, ctl.layout);
  StudySink sink(cc, plan.dt, csv, truth, po);
  if (replay_file.empty()) {
    run_closed_loop(plant, *ctl.transport, first, plan.dt, plan.steps, sink);
  } else {
    ReplayRecorder rec(sc, truth.layout(), plant, po, plan.duration, plan.dt);
    ReplayTee tee(sink, rec, truth);
    run_closed_loop(plant, *ctl.transport, first, plan.dt, plan.steps, tee);
    rec.write_html(replay_file.parent_path(), sc.name + " (collision study)",
                   replay_file.filename().string());
  }
  return sink.figures();
}

// Motion during the case: the position tasks' targets stepped by up to +-`reach` m per
// axis from their q0 values and the null-space target by up to +-`joints` rad, so the
// paper's gains (kp 625, kd 50) move the arm from rest (speeds ~0.3-1 m/s at the tip).
// (Not a start with qd0 != 0: the runner's first cycle repeats the start measurement,
// and the velocity plausibility check then sees a glitch.)
void add_motion(Scenario& sc, const RobotDescription& desc, std::mt19937_64& rng, double reach,
                double joints) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const auto T0 = dh_forward(desc, sc.q0);
  const Vec3 tip = T0[7].block<3, 3>(0, 0) * desc.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
  const Vec3 wrist = T0[5].block<3, 1>(0, 3);
  for (TaskScenario& t : sc.tasks) {
    if (t.kind != "position") continue;
    t.hold = false;
    t.x_d = (t.point == "wrist" ? wrist : tip) + reach * Vec3(u(rng), u(rng), u(rng));
  }
  Vec7 qd = sc.null_q_d.value_or(sc.q0);
  for (int j = 0; j < kJoints; ++j) qd(j) += joints * u(rng);
  sc.null_q_d = qd;
}

// A random impactor of the study: link 1..7, speed in [lo, hi] m/s,
// 0.5-5 kg, at 0.15-0.35 s, on a random point of the link's surface, its direction into
// the surface (world, at q0) tilted by up to 30 degrees.
Impactor random_impactor(std::mt19937_64& rng, const std::vector<Plant::LinkShape>& shapes,
                         const RobotDescription& desc, const Vec7& q0, double lo, double hi) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Impactor im;
  im.link = std::min(1 + static_cast<int>(u(rng) * 7.0), 7);
  im.speed = lo + (hi - lo) * u(rng);
  im.mass = 0.5 + 4.5 * u(rng);
  im.radius = 0.04;
  im.time = 0.15 + 0.2 * u(rng);
  im.lead = 0.03;
  const Plant::LinkShape& sh = shapes[static_cast<std::size_t>(im.link - 1)];
  Vec3 n;
  if (sh.half_length > 0) {
    const Vec3 a = sh.axis.normalized(), b1 = a.unitOrthogonal(), b2 = a.cross(b1);
    const double phi = 2 * std::numbers::pi * u(rng);
    n = std::cos(phi) * b1 + std::sin(phi) * b2;
    im.point = sh.center + a * (0.8 * (2 * u(rng) - 1) * sh.half_length) + sh.radius * n;
  } else {  // the tool sphere
    const double z = 2 * u(rng) - 1, phi = 2 * std::numbers::pi * u(rng);
    n = Vec3(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
    im.point = sh.center + sh.radius * n;
  }
  // Direction: into the surface (world, at q0), tilted by up to 30 degrees.
  const auto T0 = dh_forward(desc, q0);
  const Mat3 R = T0[static_cast<std::size_t>(im.link)].block<3, 3>(0, 0);
  const Vec3 inward = -(R * n);
  const Vec3 p1 = inward.unitOrthogonal(), p2 = inward.cross(p1);
  const double tilt = (std::numbers::pi / 6) * std::sqrt(u(rng)),
               psi = 2 * std::numbers::pi * u(rng);
  im.direction =
      std::cos(tilt) * inward + std::sin(tilt) * (std::cos(psi) * p1 + std::sin(psi) * p2);
  return im;
}

// Run i of the study: Case (i mod 3) without its pushes, for opt.window s, with the
// seeded motion and one random impactor at lo-hi m/s (stream offset: impacts 0, pushing
// bodies 500000); the collision pipeline on, the section 5.4 fallback off ("without any
// reaction" means none of either).
Scenario study_run(const std::array<Scenario, 3>& base, const RobotDescription& desc,
                   const std::vector<Plant::LinkShape>& shapes, const StudyOptions& opt, int i,
                   std::uint64_t offset, double lo, double hi) {
  std::mt19937_64 rng(opt.seed * std::uint64_t{1000003} + offset + static_cast<std::uint64_t>(i));
  Scenario sc = base[static_cast<std::size_t>(i % 3)];
  sc.duration = opt.window;
  sc.pushes.clear();
  sc.intervals.clear();
  add_motion(sc, desc, rng, 0.05, 0.3);
  sc.plant.impactors = {random_impactor(rng, shapes, desc, sc.q0, lo, hi)};
  sc.collision.enabled = true;
  sc.fallback_enabled = false;
  return sc;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
double maximum(const std::vector<double>& v) {
  return v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end());
}
std::string pct(long a, long b) {
  if (b == 0) return "n/a";
  char s[64];
  std::snprintf(s, sizeof s, "%.1f %% (%ld/%ld)",
                100.0 * static_cast<double>(a) / static_cast<double>(b), a, b);
  return s;
}
std::string num(double v, const char* fmt = "%.3g") {
  if (!std::isfinite(v)) return "n/a";
  char s[64];
  std::snprintf(s, sizeof s, fmt, v);
  return s;
}

// One seed's runs (the study's records) and what they yield.
struct Pair {
  RunFigures reflex, none;
  json rec;
};
struct PushRuns {
  RunFigures reflex, stop, none;
  json rec;
};
struct FalseRun {
  std::string variant, case_name;
  double duration = 0;
  bool pushes = false;  // a case with its pushes (the done-when's set), else fast motion
  RunFigures f;
};
struct SeedRuns {
  std::uint64_t seed = 0;
  bool tuning = false;
  std::vector<Pair> pairs;
  std::vector<PushRuns> pushes;
  std::vector<FalseRun> fa;
};

// A figure of the study, per seed and in the summary over seeds.
struct Figure {
  std::string key, label;
  double value = std::nan("");
  std::string text;  // as printed in the per-seed table
};

struct Aggregate {
  std::string table;
  json agg;
  json fa;
  std::vector<Figure> figures;
};

bool is_tuning(const StudyOptions& o, std::uint64_t seed) {
  return std::find(o.tuning_seeds.begin(), o.tuning_seeds.end(), seed) != o.tuning_seeds.end();
}

double pct_value(long a, long b) {
  return b > 0 ? 100.0 * static_cast<double>(a) / static_cast<double>(b) : std::nan("");
}

// The figures and the table of a set of runs: one seed's, or the pooled runs of the
// reported seeds (fa_rows: the false-alarm runs row by row; bound: the clairvoyant
// detection bound's figures, with noisy qd).
Aggregate aggregate(const std::vector<const Pair*>& pairs,
                    const std::vector<const PushRuns*>& push_runs,
                    const std::vector<const FalseRun*>& fas, bool fa_rows, bool bound) {
  Aggregate out;
  // Detection and isolation on the reflex runs (identical to the runs without reaction
  // until the detection); the 20 N class by the peak force without reaction.
  long n_contact = 0, n_det = 0, n20 = 0, n20_det = 0, n20_5ms = 0, n_iso = 0, n_iso_rule = 0,
       n_pre = 0, n_pre_false = 0, n_peak = 0, n_peak_ok = 0, n_peak_amb = 0, n_seen = 0,
       n_seen_5ms = 0, n20_l1 = 0, n20_5ms_l1 = 0, n_seen_hold = 0, n20f = 0, n20f_5ms = 0,
       n20f_l1 = 0, n20f_5ms_l1 = 0;
  std::vector<double> delay20f;  // ms from reaching 20 N (0 if detected before)
  // The clairvoyant bound on the impacts reaching 20 N (detection_bound.hpp), all and on
  // links 2-7: those it allows (SNR >= z at 5 ms after 20 N: detection possible with at
  // least 50 %), of them those the pipeline detected within 5 ms of 20 N, the sum of
  // Phi(SNR - z) (the expected share of an ideal detector), and those it allows by 10 ms.
  long nb_allow = 0, nb_allow_5ms = 0, nb_allow10 = 0, nb_allow_l1 = 0, nb_allow_5ms_l1 = 0,
       nb_allow_qd = 0;
  double nb_expect = 0, nb_expect_l1 = 0;
  std::vector<double> delay, delay20, ferr, ferr4, perr, perr4, peak_r, peak_n, dur_r, dur_n,
      ratio_peak, seen_delay;
  double missed20_torque = 0;
  std::vector<double> fit_latency;  // ms from the detection to the fit used
  std::array<long, 8> link_n{}, link_ok{};
  // Runs with a cycle in the safe hold, held torque or fault (impacts, pushes, false-alarm
  // runs): at the start, before the first contact, after it.
  long n_hold = 0, n_hold_start = 0, n_hold_after = 0;
  auto holds = [&](const RunFigures& f) {
    n_hold_start += f.hold_startup;
    n_hold += f.hold_before;
    n_hold_after += f.hold_after;
  };
  for (const Pair* pp : pairs) {
    holds(pp->reflex);
    holds(pp->none);
  }
  for (const PushRuns* pp : push_runs) {
    holds(pp->reflex);
    holds(pp->stop);
    holds(pp->none);
  }
  for (const FalseRun* fr : fas) holds(fr->f);
  for (const Pair* pp : pairs) {
    const Pair& p = *pp;
    const RunFigures& r = p.reflex;
    if (r.alarms_before_contact > 0 || p.none.alarms_before_contact > 0) ++n_pre;
    if (r.false_alarm_cycles > 0 || p.none.false_alarm_cycles > 0) ++n_pre_false;
    if (!r.contact) continue;
    ++n_contact;
    const bool det = r.detect_time >= 0;
    const double d = det ? 1e3 * (r.detect_time - r.first_contact) : 0;
    if (det) {
      ++n_det;
      delay.push_back(d);
      const std::size_t tl = static_cast<std::size_t>(r.true_link);
      if (r.detect_link == r.true_link) ++n_iso;
      if (r.detect_link == r.true_link || r.detect_link == r.rule_link_on_truth) ++n_iso_rule;
      if (r.peak_link > 0) {
        ++n_peak;
        ++link_n[tl];
        if (r.peak_link == r.true_link) {
          ++n_peak_ok;
          ++link_ok[tl];
        }
        if (r.peak_link == r.true_link || r.peak_ambiguous == r.true_link) ++n_peak_amb;
        if (r.fit_latency >= 0) fit_latency.push_back(1e3 * r.fit_latency);
      }
      if (r.force_error >= 0) {
        ferr.push_back(r.force_error);
        perr.push_back(r.point_error);
        if (r.true_link >= 4) {
          ferr4.push_back(r.force_error);
          perr4.push_back(r.point_error);
        }
      }
    }
    // The impacts the levels see, while the pipeline runs: not those whose controller
    // entered the safe hold within 5 ms of the crossing before a detection (the arm struck
    // past its limits: the input guard answers, not the pipeline).
    if (r.seen_time >= 0 && r.first_hold_after >= 0 &&
        r.first_hold_after <= r.seen_time + 5e-3 + 1e-9 &&
        !(det && r.detect_time <= r.first_hold_after))
      ++n_seen_hold;
    else if (r.seen_time >= 0) {
      ++n_seen;
      if (det) seen_delay.push_back(1e3 * (r.detect_time - r.seen_time));
      if (det && r.detect_time - r.seen_time <= 5e-3 + 1e-9) ++n_seen_5ms;
    }
    if (p.none.peak_force >= 20.0) {
      ++n20;
      const bool in5 = det && d <= 5.0 + 1e-9;
      if (r.true_link >= 2) {
        ++n20_l1;
        if (in5) ++n20_5ms_l1;
      }
      if (det) {
        ++n20_det;
        delay20.push_back(d);
        if (in5) ++n20_5ms;
      }
      if (!in5) missed20_torque = std::max(missed20_torque, p.none.torque_peak);
    }
    // Issue 19's definition: within 5 ms of the instant the force reaches 20 N (the
    // no-reaction run's force; the reflex run is the same until the detection).
    if (p.none.t20 >= 0) {
      ++n20f;
      const double d20 = det ? std::max(0.0, 1e3 * (r.detect_time - p.none.t20)) : 0.0;
      const bool in5 = det && d20 <= 5.0 + 1e-9;
      if (det) delay20f.push_back(d20);
      if (in5) ++n20f_5ms;
      if (r.true_link >= 2) {
        ++n20f_l1;
        if (in5) ++n20f_5ms_l1;
      }
      if (bound) {
        const RunFigures& b = p.none;  // the run without reaction (t20 and the bound)
        const bool allow = b.snr_bound_5ms >= b.bound_z;
        const double pd = bound_probability(b.snr_bound_5ms, b.bound_z);
        nb_allow += allow;
        nb_allow_5ms += allow && in5;
        nb_allow10 += b.snr_bound_10ms >= b.bound_z;
        nb_allow_qd += b.snr_bound_5ms_qd >= b.bound_z;
        nb_expect += pd;
        if (r.true_link >= 2) {
          nb_allow_l1 += allow;
          nb_allow_5ms_l1 += allow && in5;
          nb_expect_l1 += pd;
        }
      }
    }
    if (p.none.contact) {
      peak_r.push_back(r.peak_force);
      peak_n.push_back(p.none.peak_force);
      dur_r.push_back(1e3 * r.contact_time);
      dur_n.push_back(1e3 * p.none.contact_time);
      if (r.peak_force > 0) ratio_peak.push_back(p.none.peak_force / r.peak_force);
    }
  }
  auto fig = [&](const std::string& key, const std::string& label, double v,
                 const std::string& text) {
    out.figures.push_back({key, label, v, text});
  };
  const std::string ms = " ms";
  fig("impacts", "impacts run (reflex and no reaction each)", static_cast<double>(pairs.size()),
      std::to_string(pairs.size()));
  fig("safe_hold", "runs in the safe hold, held torque or fault after 50 ms and before a contact",
      static_cast<double>(n_hold), std::to_string(n_hold));
  fig("safe_hold_start", "... in the first 50 ms (inside the pipeline's blanking)",
      static_cast<double>(n_hold_start), std::to_string(n_hold_start));
  fig("safe_hold_after", "... after the first contact (the arm struck: the input guard)",
      static_cast<double>(n_hold_after), std::to_string(n_hold_after));
  fig("with_contact", "impacts with a contact", static_cast<double>(n_contact),
      std::to_string(n_contact));
  fig("detected", "detected (collision class) [%]", pct_value(n_det, n_contact),
      pct(n_det, n_contact));
  fig("delay_median", "detection delay, median [ms]", median(delay), num(median(delay)) + ms);
  fig("delay_max", "detection delay, max [ms]", maximum(delay), num(maximum(delay)) + ms);
  fig("reach20", "impacts reaching 20 N (no reaction)", static_cast<double>(n20),
      std::to_string(n20));
  fig("reach20_detected", "... detected [%]", pct_value(n20_det, n20), pct(n20_det, n20));
  fig("reach20_5ms", "... detected within 5 ms [%]", pct_value(n20_5ms, n20), pct(n20_5ms, n20));
  fig("reach20_5ms_links2_7", "... of those on links 2-7: within 5 ms [%]",
      pct_value(n20_5ms_l1, n20_l1), pct(n20_5ms_l1, n20_l1));
  fig("reach20_delay_median", "... delay median [ms]", median(delay20), num(median(delay20)) + ms);
  fig("reach20_delay_max", "... delay max [ms]", maximum(delay20), num(maximum(delay20)) + ms);
  fig("reach20f",
      "impacts reaching 20 N (no reaction), from the instant of 20 N:", static_cast<double>(n20f),
      std::to_string(n20f));
  fig("reach20f_5ms", "... detected within 5 ms of reaching 20 N [%]", pct_value(n20f_5ms, n20f),
      pct(n20f_5ms, n20f));
  fig("reach20f_5ms_links2_7", "... of those on links 2-7: within 5 ms of 20 N [%]",
      pct_value(n20f_5ms_l1, n20f_l1), pct(n20f_5ms_l1, n20f_l1));
  fig("reach20f_delay_max", "... delay from reaching 20 N, max [ms] (detected)", maximum(delay20f),
      num(maximum(delay20f)) + ms);
  if (bound) {
    auto share = [](double a, long b) {
      return b > 0 ? 100.0 * a / static_cast<double>(b) : std::nan("");
    };
    fig("bound_allows_5ms",
        "... the clairvoyant bound allows within 5 ms of 20 N (SNR >= z: >= 50 %) [%]",
        pct_value(nb_allow, n20f), pct(nb_allow, n20f));
    fig("bound_expected_5ms", "... the bound's expected share within 5 ms, mean Phi(SNR - z) [%]",
        share(nb_expect, n20f), num(share(nb_expect, n20f), "%.1f") + " %");
    fig("bound_allowed_detected_5ms",
        "... of those the bound allows: the pipeline's within 5 ms of 20 N [%]",
        pct_value(nb_allow_5ms, nb_allow), pct(nb_allow_5ms, nb_allow));
    fig("bound_allows_5ms_links2_7", "... links 2-7: the bound allows within 5 ms [%]",
        pct_value(nb_allow_l1, n20f_l1), pct(nb_allow_l1, n20f_l1));
    fig("bound_expected_5ms_links2_7", "... links 2-7: the bound's expected share [%]",
        share(nb_expect_l1, n20f_l1), num(share(nb_expect_l1, n20f_l1), "%.1f") + " %");
    fig("bound_allowed_detected_5ms_links2_7",
        "... links 2-7, of those the bound allows: the pipeline's within 5 ms [%]",
        pct_value(nb_allow_5ms_l1, nb_allow_l1), pct(nb_allow_5ms_l1, nb_allow_l1));
    fig("bound_allows_10ms", "... the bound allows within 10 ms of 20 N (SNR >= z) [%]",
        pct_value(nb_allow10, n20f), pct(nb_allow10, n20f));
    fig("bound_allows_5ms_qd", "... the bound on the qd samples alone allows within 5 ms [%]",
        pct_value(nb_allow_qd, n20f), pct(nb_allow_qd, n20f));
  }
  fig("reach20_missed_torque", "... not within 5 ms: their largest true joint torque [N m]",
      n20 > n20_5ms ? missed20_torque : std::nan(""),
      n20 > n20_5ms ? num(missed20_torque, "%.2f") + " N m" : "none");
  fig("seen",
      "impacts whose true torque through the filters exceeds 1.5 x the levels' model part + 2 x "
      "their noise part (no safe hold)",
      static_cast<double>(n_seen), std::to_string(n_seen));
  fig("seen_5ms", "... detected within 5 ms of that [%]", pct_value(n_seen_5ms, n_seen),
      pct(n_seen_5ms, n_seen));
  fig("seen_hold", "... left out: the controller in the safe hold within 5 ms, undetected",
      static_cast<double>(n_seen_hold), std::to_string(n_seen_hold));
  fig("seen_delay_max", "... detection after that, max [ms]", maximum(seen_delay),
      num(maximum(seen_delay)) + ms);
  fig("fitted", "isolation by the fit (of detected) [%]", pct_value(n_peak, n_det),
      pct(n_peak, n_det) + " fitted");
  fig("right_link", "... right link [%]", pct_value(n_peak_ok, n_peak), pct(n_peak_ok, n_peak));
  fig("right_or_alt", "... right link or the stated ambiguous alternative [%]",
      pct_value(n_peak_amb, n_peak), pct(n_peak_amb, n_peak));
  fig("fit_latency_median", "... the fit's report after the detection, median [ms]",
      median(fit_latency), num(median(fit_latency)) + ms);
  fig("fit_latency_max", "... the fit's report after the detection, max [ms]", maximum(fit_latency),
      num(maximum(fit_latency)) + ms);
  fig("rule_right", "isolation at the detection (the rule, before the fit): right link [%]",
      pct_value(n_iso, n_det), pct(n_iso, n_det));
  fig("rule_right_or_truth", "... right link or the rule's answer on the true torque [%]",
      pct_value(n_iso_rule, n_det), pct(n_iso_rule, n_det));
  for (int l = 1; l <= 7; ++l) {
    const auto k = static_cast<std::size_t>(l);
    fig("link" + std::to_string(l), "isolation by the fit, true link " + std::to_string(l) + " [%]",
        pct_value(link_ok[k], link_n[k]),
        std::to_string(link_ok[k]) + "/" + std::to_string(link_n[k]));
  }
  fig("force_error", "force identification error, median (all)", median(ferr),
      num(median(ferr), "%.3f"));
  fig("force_error_4_7", "force identification error, median (links 4-7)", median(ferr4),
      num(median(ferr4), "%.3f"));
  fig("point_error", "contact point error, median (all) [mm]", 1e3 * median(perr),
      num(1e3 * median(perr), "%.1f") + " mm");
  fig("point_error_4_7", "contact point error, median (links 4-7) [mm]", 1e3 * median(perr4),
      num(1e3 * median(perr4), "%.1f") + " mm");
  fig("peak_reflex", "peak contact force, median: reflex [N]", median(peak_r),
      num(median(peak_r), "%.1f") + " N");
  fig("peak_none", "peak contact force, median: no reaction [N]", median(peak_n),
      num(median(peak_n), "%.1f") + " N");
  fig("peak_ratio", "peak force ratio no reaction / reflex, median", median(ratio_peak),
      num(median(ratio_peak), "%.2f"));
  fig("contact_reflex", "time in contact, median: reflex [ms]", median(dur_r),
      num(median(dur_r), "%.0f") + ms);
  fig("contact_none", "time in contact, median: no reaction [ms]", median(dur_n),
      num(median(dur_n), "%.0f") + ms);
  fig("alarm_before_contact", "runs with a collision alarm before the first contact",
      static_cast<double>(n_pre), std::to_string(n_pre));
  fig("alarm_before_contact_false", "... not explained by a true contact (a link on the platform)",
      static_cast<double>(n_pre_false), std::to_string(n_pre_false));

  json push_agg = json::object();
  if (!push_runs.empty()) {
    std::vector<double> pk_r, pk_s, pk_n, t20_r, t20_s, t20_n, ratio_r, ratio_s;
    long det = 0, contact = 0;
    for (const PushRuns* pp : push_runs) {
      const PushRuns& p = *pp;
      if (!p.none.contact) continue;
      ++contact;
      det += p.reflex.detect_time >= 0;
      pk_r.push_back(p.reflex.peak_force);
      pk_s.push_back(p.stop.peak_force);
      pk_n.push_back(p.none.peak_force);
      t20_r.push_back(1e3 * p.reflex.over20_time);
      t20_s.push_back(1e3 * p.stop.over20_time);
      t20_n.push_back(1e3 * p.none.over20_time);
      if (p.reflex.peak_force > 0) ratio_r.push_back(p.none.peak_force / p.reflex.peak_force);
      if (p.stop.peak_force > 0) ratio_s.push_back(p.none.peak_force / p.stop.peak_force);
    }
    fig("pushes", "pushing bodies with a contact", static_cast<double>(contact),
        std::to_string(contact));
    fig("pushes_detected", "... detected (collision class) [%]", pct_value(det, contact),
        pct(det, contact));
    fig("push_peak_reflex", "... peak contact force, median: reflex [N]", median(pk_r),
        num(median(pk_r), "%.1f") + " N");
    fig("push_peak_stop", "... peak contact force, median: stop [N]", median(pk_s),
        num(median(pk_s), "%.1f") + " N");
    fig("push_peak_none", "... peak contact force, median: no reaction [N]", median(pk_n),
        num(median(pk_n), "%.1f") + " N");
    fig("push_over20_reflex", "... time above 20 N, median: reflex [ms]", median(t20_r),
        num(median(t20_r), "%.0f") + ms);
    fig("push_over20_stop", "... time above 20 N, median: stop [ms]", median(t20_s),
        num(median(t20_s), "%.0f") + ms);
    fig("push_over20_none", "... time above 20 N, median: no reaction [ms]", median(t20_n),
        num(median(t20_n), "%.0f") + ms);
    push_agg = {{"pushes", contact},
                {"detected", det},
                {"peak_force_median_reflex", median(pk_r)},
                {"peak_force_median_stop", median(pk_s)},
                {"peak_force_median_no_reaction", median(pk_n)},
                {"peak_ratio_median_reflex", median(ratio_r)},
                {"peak_ratio_median_stop", median(ratio_s)},
                {"over20_ms_median_reflex", median(t20_r)},
                {"over20_ms_median_stop", median(t20_s)},
                {"over20_ms_median_no_reaction", median(t20_n)}};
  }

  // False alarms: the cases with their pushes (nominal, +-10 % masses, friction), fast
  // free motion.
  long fa_false = 0, fa_collision = 0, fa_false_pushes = 0, fa_collision_pushes = 0;
  long fa_fast_in_contact = 0;
  double fa_fast_share_min = -1, fa_fast_share_max = -1;
  std::ostringstream rows;
  for (const FalseRun* fr : fas) {
    const RunFigures& f = fr->f;
    fa_false += f.false_alarm_cycles;
    fa_collision += f.collision_cycles;
    if (fr->pushes) {
      fa_false_pushes += f.false_alarm_cycles;
      fa_collision_pushes += f.collision_cycles;
    } else if (f.false_alarm_cycles_in_contact > 0) {
      fa_fast_in_contact += f.false_alarm_cycles_in_contact;
      fa_fast_share_min = fa_fast_share_min < 0
                              ? f.false_alarm_truth_min
                              : std::min(fa_fast_share_min, f.false_alarm_truth_min);
      fa_fast_share_max = std::max(fa_fast_share_max, f.false_alarm_truth_max);
    }
    rows << "| " << fr->variant << " | " << fr->case_name << " | " << fr->duration << " | "
         << f.collision_cycles << " | " << f.false_alarm_cycles << " | " << f.truth_collision_cycles
         << " | " << f.contact_cycles << " | " << num(f.link_contact_peak, "%.1f") << " N m | "
         << num(f.max_speed, "%.2f") << " rad/s |\n";
    out.fa.push_back({{"variant", fr->variant},
                      {"case", fr->case_name},
                      {"duration", fr->duration},
                      {"collision_cycles", f.collision_cycles},
                      {"contact_cycles", f.contact_cycles},
                      {"truth_collision_cycles", f.truth_collision_cycles},
                      {"false_alarm_cycles", f.false_alarm_cycles},
                      {"false_alarm_cycles_in_contact", f.false_alarm_cycles_in_contact},
                      {"false_alarm_truth_min", f.false_alarm_truth_min},
                      {"false_alarm_truth_max", f.false_alarm_truth_max},
                      {"link_contact_peak", f.link_contact_peak},
                      {"max_speed", f.max_speed},
                      {"pre_hp", std::vector<double>(f.pre_hp.data(), f.pre_hp.data() + 7)},
                      {"pre_up", std::vector<double>(f.pre_up.data(), f.pre_up.data() + 7)},
                      {"hold_before_contact", f.hold_before}});
  }
  if (!fas.empty()) {
    fig("fa_pushes_collision",
        "false-alarm runs, Cases I-III with their pushes: collision-class cycles",
        static_cast<double>(fa_collision_pushes), std::to_string(fa_collision_pushes));
    fig("fa_pushes_false", "... false (no true crossing of the levels)",
        static_cast<double>(fa_false_pushes), std::to_string(fa_false_pushes));
    fig("fa_fast_collision", "false-alarm runs, fast free motion: collision-class cycles",
        static_cast<double>(fa_collision - fa_collision_pushes),
        std::to_string(fa_collision - fa_collision_pushes));
    fig("fa_fast_false", "... false (no true crossing of the levels)",
        static_cast<double>(fa_false - fa_false_pushes),
        std::to_string(fa_false - fa_false_pushes));
    // Where the judge's false cycles are (not a second judge): during a true contact of a
    // link, whose torque through the filters is below the levels and the model error
    // makes up the rest, or with no link in contact at all.
    fig("fa_fast_false_in_contact",
        "... of those, during a true link contact (its torque through the filters, "
        "min-max share of the levels)",
        static_cast<double>(fa_fast_in_contact),
        std::to_string(fa_fast_in_contact) + (fa_fast_in_contact > 0
                                                  ? " (" + num(fa_fast_share_min, "%.2f") + "-" +
                                                        num(fa_fast_share_max, "%.2f") + ")"
                                                  : std::string()));
  }

  std::ostringstream t;
  t << "| figure | value |\n|---|---|\n";
  for (const Figure& f : out.figures) {
    std::string label = f.label;
    if (const auto b = label.rfind(" ["); b != std::string::npos && label.back() == ']')
      label.resize(b);
    t << "| " << label << " | " << f.text << " |\n";
  }
  if (fa_rows && !fas.empty()) {
    t << "\n| false-alarm run | case | s | collision-class cycles | ... false (no true crossing) | "
         "cycles the true accidental torque crosses the levels | contact-class cycles | "
         "links on the platform: peak torque | largest joint speed |\n"
         "|---|---|---|---|---|---|---|---|---|\n"
      << rows.str();
    t << "\ncollision-class cycles over all false-alarm runs: " << fa_collision
      << ", false (no true crossing of the levels within 50 ms): " << fa_false << "\n";
  }
  out.table = t.str();
  out.agg = {{"impacts", pairs.size()},
             {"with_contact", n_contact},
             {"detected", n_det},
             {"delay_ms_median", median(delay)},
             {"delay_ms_max", maximum(delay)},
             {"reaching_20N", n20},
             {"reaching_20N_detected", n20_det},
             {"reaching_20N_within_5ms", n20_5ms},
             {"reaching_20N_links_2_7", n20_l1},
             {"reaching_20N_links_2_7_within_5ms", n20_5ms_l1},
             {"reaching_20N_delay_ms_max", maximum(delay20)},
             {"reaching_20N_missed_largest_joint_torque", missed20_torque},
             {"reaching_20N_from20", n20f},
             {"reaching_20N_within_5ms_of_20N", n20f_5ms},
             {"reaching_20N_links_2_7_from20", n20f_l1},
             {"reaching_20N_links_2_7_within_5ms_of_20N", n20f_5ms_l1},
             {"reaching_20N_delay_from20_ms_max", maximum(delay20f)},
             {"bound", bound ? json{{"allows_5ms", nb_allow},
                                    {"allowed_within_5ms", nb_allow_5ms},
                                    {"expected_5ms", nb_expect},
                                    {"allows_5ms_links_2_7", nb_allow_l1},
                                    {"allowed_within_5ms_links_2_7", nb_allow_5ms_l1},
                                    {"expected_5ms_links_2_7", nb_expect_l1},
                                    {"allows_10ms", nb_allow10},
                                    {"allows_5ms_qd", nb_allow_qd}}
                             : json()},
             {"seen", n_seen},
             {"seen_within_5ms", n_seen_5ms},
             {"seen_in_safe_hold", n_seen_hold},
             {"seen_delay_ms_max", maximum(seen_delay)},
             {"isolated_right_at_detection", n_iso},
             {"isolated_right_or_rule_at_detection", n_iso_rule},
             {"isolated_by_fit", n_peak},
             {"isolated_right_by_fit", n_peak_ok},
             {"isolated_right_or_ambiguous_by_fit", n_peak_amb},
             {"fit_latency_ms_median", median(fit_latency)},
             {"force_error_median", median(ferr)},
             {"force_error_median_links_4_7", median(ferr4)},
             {"point_error_median", median(perr)},
             {"point_error_median_links_4_7", median(perr4)},
             {"peak_force_median_reflex", median(peak_r)},
             {"peak_force_median_no_reaction", median(peak_n)},
             {"contact_ms_median_reflex", median(dur_r)},
             {"contact_ms_median_no_reaction", median(dur_n)},
             {"runs_with_alarm_before_contact", n_pre},
             {"runs_with_false_alarm", n_pre_false},
             {"runs_in_safe_hold_before_contact", n_hold},
             {"runs_in_safe_hold_at_start", n_hold_start},
             {"runs_in_safe_hold_after_contact", n_hold_after},
             {"pushes", push_agg},
             {"false_alarm_cycles", fa_false},
             {"false_alarm_cycles_pushes", fa_false_pushes},
             {"false_alarm_runs_collision_cycles", fa_collision},
             {"false_alarm_runs_collision_cycles_pushes", fa_collision_pushes}};
  return out;
}

// The done-when targets of issue 19, on every reported seed (docs/collisions.md).
struct Target {
  const char* key;
  const char* label;
  const char* goal;
  bool at_least;
  double level;
};
constexpr Target kTargets[] = {
    // Counted from the instant the force reaches 20 N (the issue's "impacts reaching 20 N:
    // detected within 5 ms"); the rows counted from the first contact stay in the table.
    {"reach20f_5ms", "impacts reaching 20 N detected within 5 ms of reaching it [%]", ">= 99 %",
     true, 99.0},
    {"reach20f_delay_max", "... their largest delay from reaching 20 N [ms]", "<= 10 ms", false,
     10.0},
    {"right_link", "right link by the fit [%]", ">= 90 %", true, 90.0},
    {"right_or_alt", "right link or the stated alternative [%]", ">= 98 %", true, 98.0},
    {"pushes_detected", "pushing bodies detected [%]", ">= 98 %", true, 98.0},
    {"force_error_4_7", "force error, median, links 4-7", "<= 0.05", false, 0.05},
    {"point_error_4_7", "contact point error, median, links 4-7 [mm]", "<= 15 mm", false, 15.0},
    {"fa_pushes_collision", "collision-class cycles in Cases I-III with their pushes", "0", false,
     0.0},
    {"safe_hold", "(validity) runs in the safe hold after 50 ms, before a contact", "0", false,
     0.0}};
}  // namespace

json trace_impact_scenario(const std::filesystem::path& scenario,
                           const std::filesystem::path& csv) {
  const Scenario sc = load_scenario(scenario);
  // The bounds of `run` (RunLimits): every cycle is a row here.
  const RunLimits limits{};
  const auto steps = static_cast<long long>(std::llround(sc.duration / sc.dt));
  if (steps > limits.max_steps)
    throw ScenarioError(scenario.string() + ": field 'duration': " + num_text(sc.duration) +
                        " s is " + std::to_string(steps) +
                        " cycles, more than the trace's bound of " +
                        std::to_string(limits.max_steps));
  const auto columns = static_cast<std::uintmax_t>(
      std::count(kCsvHeader, kCsvHeader + std::strlen(kCsvHeader), ',') + 1);
  const std::uintmax_t bytes = static_cast<std::uintmax_t>(steps) * (columns * 18 + 1);
  if (bytes > limits.max_csv_bytes)
    throw ScenarioError(scenario.string() + ": field 'duration': the trace would be about " +
                        std::to_string(bytes >> 20) + " MiB, more than its bound of " +
                        std::to_string(limits.max_csv_bytes >> 20) + " MiB");
  std::ofstream o(csv);
  if (!o) throw OutputError("cannot write " + csv.string());
  o << kCsvHeader;
  o.precision(9);
  const RunFigures f = run_one(sc, &o, csv.parent_path() / "replay.html");
  o.flush();
  if (!o) throw OutputError("cannot write " + csv.string());
  return to_json(f);
}

namespace {

// The options' ranges (the command line checks them too; a library caller may not).
void check_study_options(const StudyOptions& opt) {
  // The name of option `flag` ("--case-duration") as the caller spells it.
  const auto name = [&](const std::string& flag) {
    if (!opt.python_names) return flag;
    std::string n = flag.substr(2);
    std::replace(n.begin(), n.end(), '-', '_');
    return n;
  };
  if (opt.count < 0 || opt.count > 100000)
    throw std::invalid_argument(name("--count") + ": 0 to 100000");
  if (opt.pushes < 0 || opt.pushes > 100000)
    throw std::invalid_argument(name("--pushes") + ": 0 to 100000");
  if (opt.jobs < 1 || opt.jobs > 64) throw std::invalid_argument("--jobs: expected 1 to 64");
  if (opt.seeds.size() > 1000) throw std::invalid_argument("--seeds: at most 1000 seeds");
  if (!(opt.q_noise >= 0 && opt.q_noise <= 0.01) || !(opt.qd_noise >= 0 && opt.qd_noise <= 1) ||
      !(opt.encoder_counts_per_rev >= 0 && opt.encoder_counts_per_rev <= 1e9) ||
      opt.sensor_delay < 0 || opt.sensor_delay > kMaxSensorDelay)
    throw std::invalid_argument(
        "sensor: q noise 0-0.01 rad, qd noise 0-1 rad/s, counts 0-1e9, delay 0-" +
        std::to_string(kMaxSensorDelay) + " cycles");
  if (!(opt.mass_error >= 0 && opt.mass_error <= 0.5))
    throw std::invalid_argument("--mass-error: 0 to 0.5");
  // The runs' lengths: every impact run is `window` long, every Case I-III false-alarm run
  // min(its case's duration, case_duration). Each must be a run plan_run() accepts (at
  // least one cycle, at most RunLimits::max_steps of them) at the cases' dt, else its
  // error would blame the case file's field 'duration'; a NaN would pass std::min.
  constexpr double kCaseDt = 1e-3;  // sim_host/scenarios/case*.json
  const double max_duration = static_cast<double>(RunLimits{}.max_steps) * kCaseDt;
  const auto check_length = [&](const std::string& option, double v) {
    if (!(std::isfinite(v) && v >= kCaseDt && v <= max_duration))
      throw std::invalid_argument(option + ": expected a number of seconds from " +
                                  num_text(kCaseDt) + " (one cycle of the cases' dt) to " +
                                  num_text(max_duration) + " (RunLimits::max_steps cycles), got " +
                                  num_text(v));
  };
  check_length(name("--window"), opt.window);
  check_length(name("--case-duration"), opt.case_duration);
  if (opt.trace_index >= opt.count)
    throw std::invalid_argument("--trace-index: " + std::to_string(opt.trace_index) +
                                " is not one of the study's impacts (0 to --count - 1 = " +
                                std::to_string(opt.count - 1) + ")");
  if (opt.trace_index >= 0 && opt.out_dir.empty())
    throw std::invalid_argument("--trace-index needs an output folder");
}

// The figures of every seed and pooled over the reported ones.
struct StudyFigures {
  std::vector<Aggregate> per_seed;
  Aggregate pooled;
  std::vector<std::size_t> reported;  // seeds (indices) in the spread and the pool
  bool none_reported = false;         // every seed a tuning seed: all are reported
};

// One study: its runs are set up seed by seed (impact pairs, pushing bodies, false-alarm
// runs), run in one parallel pass, then aggregated per seed and pooled.
class CollisionStudy {
 public:
  explicit CollisionStudy(const StudyOptions& opt)
      : opt_(opt),
        seeds_(opt.seeds.empty() ? std::vector<std::uint64_t>{opt.seed} : opt.seeds),
        runs_(seeds_.size()) {
    for (std::size_t i = 0; i < 3; ++i) {
      base_[i] = load_scenario(scenario_path(kCases[i]));
      // The study's plant sensors (exact by default), stated to the controller as they
      // are (sensing.hpp): its plausibility gates and the collision levels follow them.
      base_[i].sensing.encoder_counts_per_rev = opt.encoder_counts_per_rev;
      base_[i].sensing.q_noise = opt.q_noise;
      base_[i].sensing.qd_noise = opt.qd_noise;
      base_[i].collision.noise_levels = true;
      base_[i].collision.derived_levels = opt.derived_levels;
      base_[i].collision.noise_at_pose = opt.noise_at_pose;
      base_[i].collision.velocity_window = opt.velocity_window;
      base_[i].collision.velocity_window_baseline = opt.velocity_window_baseline;
      base_[i].collision.velocity_window_delay = opt.sensor_delay;
      base_[i].collision.derived_window_levels = opt.derived_window_levels;
      base_[i].sensing.estimator = opt.estimator;
      SensorOptions& so = base_[i].plant.sensor;
      so.encoder_counts_per_rev = opt.encoder_counts_per_rev;
      so.q_noise = opt.q_noise;
      so.qd_noise = opt.qd_noise;
      so.delay_cycles = opt.sensor_delay;
    }
    desc_ = load_robot(base_[0]);
    const Plant probe(desc_, PlantOptions{});
    for (int l = 1; l <= kJoints; ++l) shapes_.push_back(probe.link_shape(l));
  }

  // Every seed's runs, then one parallel pass over all of them.
  void run() {
    for (std::size_t s = 0; s < seeds_.size(); ++s) {
      SeedRuns& sr = runs_[s];
      StudyOptions o = opt_;
      o.seed = seeds_[s];
      sr.seed = o.seed;
      sr.tuning = is_tuning(opt_, o.seed);
      add_impacts(sr, o, s == 0);
      add_pushes(sr, o);
      if (opt_.false_alarms) add_false_alarms(sr, o);
    }
    if (opt_.trace_index >= 0) make_output_dir(opt_.out_dir);
    parallel_runs(
        static_cast<int>(jobs_.size()), opt_.jobs,
        [&](int i) {
          Job& j = jobs_[static_cast<std::size_t>(i)];
          if (j.csv.empty()) {
            *j.out = run_one(j.sc, nullptr);
            return;
          }
          std::ofstream o(j.csv);
          o << kCsvHeader;
          o.precision(9);
          *j.out = run_one(j.sc, &o, j.replay);
          if (!o) throw OutputError("cannot write " + j.csv.string());
        },
        "collisions", opt_.progress);
  }

  // Per seed, and pooled over the reported seeds (all seeds if every one is a tuning seed).
  StudyFigures figures() const {
    StudyFigures f;
    std::vector<const Pair*> pool_pairs;
    std::vector<const PushRuns*> pool_pushes;
    std::vector<const FalseRun*> pool_fa;
    for (std::size_t s = 0; s < runs_.size(); ++s)
      if (!runs_[s].tuning) f.reported.push_back(s);
    f.none_reported = f.reported.empty();
    if (f.none_reported)
      for (std::size_t s = 0; s < runs_.size(); ++s) f.reported.push_back(s);
    for (std::size_t s = 0; s < runs_.size(); ++s) {
      std::vector<const Pair*> pp;
      std::vector<const PushRuns*> pu;
      std::vector<const FalseRun*> fa;
      for (const Pair& p : runs_[s].pairs) pp.push_back(&p);
      for (const PushRuns& p : runs_[s].pushes) pu.push_back(&p);
      for (const FalseRun& r : runs_[s].fa) fa.push_back(&r);
      f.per_seed.push_back(aggregate(pp, pu, fa, true, opt_.qd_noise > 0));
      if (reported(f, s)) {
        pool_pairs.insert(pool_pairs.end(), pp.begin(), pp.end());
        pool_pushes.insert(pool_pushes.end(), pu.begin(), pu.end());
        pool_fa.insert(pool_fa.end(), fa.begin(), fa.end());
      }
    }
    f.pooled = aggregate(pool_pairs, pool_pushes, pool_fa, false, opt_.qd_noise > 0);
    return f;
  }

  // The study's conditions in words (the table's last line, study.json "conditions").
  std::string conditions_text() const {
    const auto v7 = [](const Vec7& v, const char* format) {
      std::string s;
      for (int j = 0; j < 7; ++j) s += (j ? ", " : "") + num(v[j], format);
      return s;
    };
    std::string text = "sensors ";
    if (opt_.q_noise > 0 || opt_.qd_noise > 0 || opt_.encoder_counts_per_rev > 0 ||
        opt_.sensor_delay > 0) {
      text += "q noise " + num(opt_.q_noise) + " rad, qd noise " + num(opt_.qd_noise) + " rad/s, " +
              (opt_.encoder_counts_per_rev > 0 ? num(opt_.encoder_counts_per_rev, "%.0f")
                                               : std::string("no")) +
              " counts/rev, delay " + std::to_string(opt_.sensor_delay) + " cycles";
    } else {
      text += "exact";
    }
    if (opt_.qd_noise > 0) {
      // The levels' noise margin (setup.cpp, collision noise_levels: the same call).
      fw::CollisionConfig cc{};
      cc.velocity_window = opt_.velocity_window;
      const fw::DetectionLevels lv =
          scenario_noise_levels(base_[0], cc, base_[0].null_q_d.value_or(base_[0].q0), base_[0].dt);
      const fw::DetectionNoise& n = lv.noise;
      text += std::string(opt_.estimator ? ", the velocity estimator on" : "") + " (K_det " +
              num(cc.detection_gain, "%.0f") +
              " 1/s; the levels raised by z = " + num(lv.sigmas, "%.2f") + " sigma (" +
              num(cc.false_alarms_per_hour) + " false alarms per hour) of r_det: sigma [" +
              v7(n.residual, "%.2f") + "] N m, of r_hp: [" + v7(n.impact, "%.2f") + "] N m" +
              (opt_.estimator ? ", Case I's" : "") + ")";
    }
    if (opt_.velocity_window > 0) {
      // collision.hpp, velocity_window_update(); z over its signals too
      // (derive_detection_levels()).
      const fw::CollisionConfig cc{};
      text +=
          "; the velocity-window test on (N " + std::to_string(opt_.velocity_window) +
          ", baseline " + std::to_string(opt_.velocity_window_baseline) + ", delay " +
          std::to_string(opt_.sensor_delay) + " cycles; every level's z = " +
          num(fw::sigma_multiple(cc.false_alarms_per_hour, base_[0].dt, fw::kVelocityWindowSignals),
              "%.2f") +
          ", " + std::to_string(fw::kVelocityWindowSignals) + " signals";
      if (opt_.derived_window_levels) {
        // setup.cpp, collision derived_window_levels: the same call.
        fw::CollisionConfig wc{};
        wc.velocity_window = opt_.velocity_window;
        wc.velocity_window_baseline = opt_.velocity_window_baseline;
        wc.velocity_window_delay = opt_.sensor_delay;
        const fw::VelocityWindowModel wm = fw::velocity_window_model(
            wc, Vec7::Constant(base_[0].observer_gain), base_[0].discretization == "euler",
            fw::ModelUncertainty{}, stated_sensor_model(base_[0]), base_[0].dt);
        text += "; its model term derived from the stated model uncertainty: t_W [" +
                v7(wm.torque, "%.3f") + "] N m, t_F [" + v7(wm.friction, "%.3f") + "] N m below " +
                num(wm.stop_speed, "%.3g") + " rad/s, s " + num(wm.margin, "%.2f");
      } else {
        text += "; its model term the tuned t_W and s";
      }
      text += ")";
    }
    text += "; impact and push runs: " +
            (opt_.mass_error > 0 ? "masses x (1 +- " + num(opt_.mass_error) + ")"
                                 : std::string("nominal masses")) +
            (opt_.friction ? ", friction" : "");
    return text;
  }

  // The table: one seed's, or every figure per seed with its spread and the pool; then
  // the done-when targets on every reported seed (their rows go into `targets`).
  std::string table(const StudyFigures& f, const std::string& conditions, double wall,
                    json& targets) const {
    std::ostringstream t;
    if (seeds_.size() == 1)
      t << f.per_seed[0].table;
    else
      spread_table(t, f);
    // The done-when targets, on every reported seed.
    t << "\n| done-when target (issue 19) | goal | per reported seed | met on every reported seed "
         "|\n|---|---|---|---|\n";
    targets = json::array();
    for (const Target& g : kTargets) {
      std::size_t k = 0;
      while (k < f.pooled.figures.size() && f.pooled.figures[k].key != g.key) ++k;
      if (k == f.pooled.figures.size()) continue;
      bool met = true;
      std::string vals;
      for (std::size_t s : f.reported) {
        const double v = f.per_seed[s].figures[k].value;
        const bool ok =
            std::isfinite(v) && (g.at_least ? v >= g.level - 1e-9 : v <= g.level + 1e-9);
        met = met && ok;
        vals += (vals.empty() ? "" : ", ") + num(v) + (ok ? "" : " (no)");
      }
      t << "| " << g.label << " | " << g.goal << " | " << vals << " | " << (met ? "yes" : "no")
        << " |\n";
      targets.push_back({{"key", g.key}, {"goal", g.goal}, {"met", met}});
    }
    std::string tuning_text;
    for (std::uint64_t s : opt_.tuning_seeds)
      tuning_text += (tuning_text.empty() ? "" : ", ") + std::to_string(s);
    t << "\nstudy: seeds ";
    for (std::size_t s = 0; s < runs_.size(); ++s) t << (s ? ", " : "") << seed_name(s);
    t << "; tuning seeds (levels tuned on them, left out of the spread and the pooled figures): "
      << (tuning_text.empty() ? "none" : tuning_text)
      << (f.none_reported ? " (every seed is one: the figures are over all)" : "") << "; "
      << opt_.count << " impacts and " << opt_.pushes << " pushing bodies per seed; " << conditions
      << "; " << jobs_.size() << " runs in " << num(wall, "%.1f") << " s wall with " << opt_.jobs
      << " job(s)\n";
    return t.str();
  }

  // study.json: the options, the pooled aggregate, the targets, every seed's figures and
  // every run.
  json to_study_json(const StudyFigures& f, const std::string& conditions, const json& targets,
                     double wall) const {
    json seeds_json = json::array(), impacts = json::array(), fa_runs = json::array();
    for (std::size_t s = 0; s < runs_.size(); ++s) {
      for (const Pair& p : runs_[s].pairs) {
        json r = p.rec;
        r["seed"] = runs_[s].seed;
        r["reflex"] = to_json(p.reflex);
        r["no_reaction"] = to_json(p.none);
        impacts.push_back(r);
      }
      for (const PushRuns& p : runs_[s].pushes) {
        json r = p.rec;
        r["seed"] = runs_[s].seed;
        r["reflex"] = to_json(p.reflex);
        r["stop"] = to_json(p.stop);
        r["no_reaction"] = to_json(p.none);
        impacts.push_back(r);
      }
      json figs = json::object();
      for (const Figure& fig : f.per_seed[s].figures)
        figs[fig.key] = std::isfinite(fig.value) ? json(fig.value) : json();
      seeds_json.push_back({{"seed", runs_[s].seed},
                            {"tuning", runs_[s].tuning},
                            {"aggregate", f.per_seed[s].agg},
                            {"figures", figs},
                            {"table", f.per_seed[s].table}});
      for (json r : f.per_seed[s].fa) {
        r["seed"] = runs_[s].seed;
        fa_runs.push_back(r);
      }
    }
    return {{"seeds", seeds_},
            {"tuning_seeds", opt_.tuning_seeds},
            {"count", opt_.count},
            {"pushes", opt_.pushes},
            {"window", opt_.window},
            {"conditions", conditions},
            {"sensor",
             {{"q_noise", opt_.q_noise},
              {"qd_noise", opt_.qd_noise},
              {"encoder_counts_per_rev", opt_.encoder_counts_per_rev},
              {"delay_cycles", opt_.sensor_delay},
              {"estimator", opt_.estimator}}},
            {"mass_error", opt_.mass_error},
            {"friction", opt_.friction},
            {"aggregate", f.pooled.agg},
            {"targets", targets},
            {"per_seed", seeds_json},
            {"impacts", impacts},  // every seed's impacts and pushing bodies ("seed")
            {"false_alarm_runs", fa_runs},
            {"wall_time_s", wall}};
  }

  void write(const StudyResult& res, const StudyFigures& f) const {
    if (opt_.out_dir.empty()) return;
    make_output_dir(opt_.out_dir);
    write_text_file(opt_.out_dir / "study.json", res.json.dump(1) + "\n");
    write_text_file(opt_.out_dir / "table.md", res.table);
    if (seeds_.size() > 1)
      for (std::size_t s = 0; s < runs_.size(); ++s)
        write_text_file(opt_.out_dir / ("seed_" + std::to_string(runs_[s].seed) + ".md"),
                        f.per_seed[s].table);
  }

 private:
  struct Job {
    Scenario sc;
    RunFigures* out = nullptr;
    std::filesystem::path csv, replay;  // the traced impact
  };
  static constexpr std::array<const char*, 3> kCases = {"case1", "case2", "case3"};

  // A run's own sensor noise stream and model error (the sign of the mass error drawn
  // from the run's seed; the reflex and no-reaction runs of one impact share both, so
  // that they are the same run until the detection).
  void conditions(Scenario& sc, std::uint64_t seed, std::uint64_t stream, bool model_error) const {
    sc.plant.sensor.seed = seed * std::uint64_t{1000003} + stream + 1;
    if (model_error && opt_.mass_error > 0) {
      std::mt19937_64 rng(seed * std::uint64_t{7919} + stream);
      sc.plant.mismatch.mass_scale = 1.0 + (rng() % 2 ? opt_.mass_error : -opt_.mass_error);
    }
    if (model_error && opt_.friction) {
      sc.plant.mismatch.viscous = kFriction;
      sc.plant.mismatch.coulomb = kFriction;
    }
  }

  // The impacts, each run with the reflex and without reaction (the first seed's
  // --trace-index run traced).
  void add_impacts(SeedRuns& sr, const StudyOptions& o, bool first_seed) {
    sr.pairs.resize(static_cast<std::size_t>(opt_.count));
    for (int i = 0; i < opt_.count; ++i) {
      Scenario sc = study_run(base_, desc_, shapes_, o, i, 0, 0.2, 1.5);
      conditions(sc, o.seed, static_cast<std::uint64_t>(i), true);
      const Impactor& im = sc.plant.impactors[0];
      Pair& pr = sr.pairs[static_cast<std::size_t>(i)];
      pr.rec = {{"index", i},
                {"case", kCases[static_cast<std::size_t>(i % 3)]},
                {"aimed_link", im.link},
                {"speed", im.speed},
                {"mass", im.mass},
                {"impact_time", im.time},
                {"point", {im.point.x(), im.point.y(), im.point.z()}},
                {"direction", {im.direction.x(), im.direction.y(), im.direction.z()}},
                {"mass_scale", sc.plant.mismatch.mass_scale}};
      sc.collision.reaction = "reflex";
      jobs_.push_back({sc, &pr.reflex, {}, {}});
      sc.collision.reaction = "continue";
      Job none{sc, &pr.none, {}, {}};
      if (first_seed && i == opt_.trace_index) {
        none.csv = opt_.out_dir / ("impact_" + std::to_string(i) + ".csv");
        none.replay = opt_.out_dir / ("impact_" + std::to_string(i) + ".replay.html");
      }
      jobs_.push_back(none);
    }
  }

  // Pushing bodies (Impactor::push_time): driven on for 0.15 s after the contact, then
  // held for 0.3 s: where a reaction matters. Each run with the reflex, the stop and no
  // reaction.
  void add_pushes(SeedRuns& sr, const StudyOptions& o) {
    sr.pushes.resize(static_cast<std::size_t>(opt_.pushes));
    for (int i = 0; i < opt_.pushes; ++i) {
      Scenario sc = study_run(base_, desc_, shapes_, o, i, 500000, 0.05, 0.25);
      conditions(sc, o.seed, 500000 + static_cast<std::uint64_t>(i), true);
      Impactor& im = sc.plant.impactors[0];
      im.push_time = 0.15;
      im.hold_time = 0.3;
      PushRuns& pr = sr.pushes[static_cast<std::size_t>(i)];
      pr.rec = {{"index", i},
                {"kind", "push"},
                {"case", kCases[static_cast<std::size_t>(i % 3)]},
                {"aimed_link", im.link},
                {"speed", im.speed},
                {"impact_time", im.time},
                {"mass_scale", sc.plant.mismatch.mass_scale}};
      sc.collision.reaction = "reflex";
      jobs_.push_back({sc, &pr.reflex, {}, {}});
      sc.collision.reaction = "stop";
      jobs_.push_back({sc, &pr.stop, {}, {}});
      sc.collision.reaction = "continue";
      jobs_.push_back({sc, &pr.none, {}, {}});
    }
  }

  // False alarms: the cases with their pushes, model mismatch, fast free motion.
  void add_false_alarms(SeedRuns& sr, const StudyOptions& o) {
    struct Variant {
      std::string name;
      double mass = 1.0;
      bool friction = false;
      bool fast = false;
    };
    const std::vector<Variant> variants = {
        {"pushes", 1.0, false, false},
        {"pushes, masses -10 %", 0.9, false, false},
        {"pushes, masses +10 %", 1.1, false, false},
        {"pushes, friction", 1.0, true, false},
        {"pushes, masses -10 %, friction", 0.9, true, false},
        {"pushes, masses +10 %, friction", 1.1, true, false},
        {"fast motion", 1.0, false, true},
        {"fast motion, masses +10 %", 1.1, false, true},
        {"fast motion, masses -10 %, friction", 0.9, true, true}};
    sr.fa.resize(variants.size() * 3);
    for (std::size_t v = 0; v < variants.size(); ++v) {
      for (std::size_t c = 0; c < 3; ++c) {
        const Variant& var = variants[v];
        Scenario sc = base_[c];
        sc.collision.enabled = true;
        sc.collision.reaction = "continue";
        conditions(sc, o.seed, 900000 + 3 * v + c, false);
        sc.plant.mismatch.mass_scale = var.mass;
        if (var.friction) {
          sc.plant.mismatch.viscous = kFriction;
          sc.plant.mismatch.coulomb = kFriction;
        }
        if (var.fast) {
          std::mt19937_64 rng(o.seed + 77 * c);
          add_motion(sc, desc_, rng, 0.08, 0.4);
          sc.pushes.clear();
          sc.intervals.clear();
          sc.duration = 2.0;
        } else {
          sc.duration = std::min(sc.duration, opt_.case_duration);
          std::vector<Push> keep;
          for (const Push& p : sc.pushes)
            if (p.t_end <= sc.duration) keep.push_back(p);
          sc.pushes = keep;
          std::vector<Interval> iv;
          for (const Interval& x : sc.intervals)
            if (x.end <= sc.duration) iv.push_back(x);
          sc.intervals = iv;
        }
        FalseRun& fr = sr.fa[3 * v + c];
        fr.variant = var.name;
        fr.case_name = kCases[c];
        fr.duration = sc.duration;
        fr.pushes = !var.fast;
        jobs_.push_back({sc, &fr.f, {}, {}});
      }
    }
  }

  // The spread over the reported seeds: one column per seed, then min / median / max.
  void spread_table(std::ostringstream& t, const StudyFigures& f) const {
    t << "| figure |";
    for (std::size_t s = 0; s < runs_.size(); ++s) t << " seed " << seed_name(s) << " |";
    t << " min / median / max over reported seeds | pooled (reported seeds) |\n|---|";
    for (std::size_t s = 0; s <= runs_.size(); ++s) t << "---|";
    t << "---|\n";
    for (std::size_t k = 0; k < f.pooled.figures.size(); ++k) {
      const Figure& pf = f.pooled.figures[k];
      t << "| " << pf.label << " |";
      std::vector<double> v;
      for (std::size_t s = 0; s < runs_.size(); ++s) {
        const Figure& fig = f.per_seed[s].figures[k];
        t << " " << num(fig.value) << " |";
        if (reported(f, s) && std::isfinite(fig.value)) v.push_back(fig.value);
      }
      std::sort(v.begin(), v.end());
      t << " "
        << (v.empty() ? std::string("n/a")
                      : num(v.front()) + " / " + num(median(v)) + " / " + num(v.back()))
        << " | " << pf.text << " |\n";
    }
  }

  static bool reported(const StudyFigures& f, std::size_t s) {
    return std::find(f.reported.begin(), f.reported.end(), s) != f.reported.end();
  }

  std::string seed_name(std::size_t s) const {
    return std::to_string(runs_[s].seed) + (runs_[s].tuning ? " (tuning)" : "");
  }

  // The friction of the runs with friction (viscous N m s/rad and Coulomb N m per joint).
  inline static const Vec7 kFriction = (Vec7() << 0.5, 0.5, 0.3, 0.3, 0.1, 0.1, 0.05).finished();

  const StudyOptions& opt_;
  std::vector<std::uint64_t> seeds_;
  std::array<Scenario, 3> base_;
  RobotDescription desc_;
  std::vector<Plant::LinkShape> shapes_;
  std::vector<SeedRuns> runs_;
  std::vector<Job> jobs_;
};

}  // namespace

StudyResult run_collision_study(const StudyOptions& opt) {
  check_study_options(opt);
  const auto t0 = Clock::now();
  CollisionStudy study(opt);
  study.run();
  const StudyFigures f = study.figures();
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  const std::string conditions = study.conditions_text();
  StudyResult res;
  json targets;
  res.table = study.table(f, conditions, wall, targets);
  res.json = study.to_study_json(f, conditions, targets, wall);
  study.write(res, f);
  return res;
}

}  // namespace lwrctl::sim
