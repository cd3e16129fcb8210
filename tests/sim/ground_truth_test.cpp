// The runner's pieces (sim_host/src): ground truth = the firmware's task_law.hpp
// functions on the plant's true state, for any force axis and any number of force
// tasks; the transport seam of the closed loop.
#include "plant/ground_truth.hpp"

#include <gtest/gtest.h>

#include "runs/closed_loop.hpp"
#include "lwrctl/firmware/task_stack.hpp"
#include "lwrctl/sim/runner.hpp"
#include "report/output.hpp"
#include "runs/setup.hpp"
#include "report/statistics.hpp"

namespace lwrctl::sim {
namespace {

namespace fw = lwrctl::firmware;
using nlohmann::json;

// Not one of the paper's stacks: force along x AND along z, and a y position, at the tip.
using TwoForces = fw::TaskStack<fw::Level<fw::ForceTask<fw::axis::kX>, fw::ForceTask<fw::axis::kZ>,
                                          fw::PositionTask<fw::TaskPoint::kToolTip, fw::axis::kY>>,
                                fw::Level<fw::PositionTask<fw::TaskPoint::kWrist, fw::axis::kXY>>>;

const Vec7 kQ0 = (Vec7() << 0, M_PI / 6, 0, -M_PI / 2, 0, M_PI / 3, 0).finished();

TaskLayout two_forces_layout() {
  TaskLayout l;
  for (const fw::TaskSpec& s : TwoForces::kTables.tasks) l.specs.push_back(s);
  l.targets.resize(l.specs.size());
  l.targets[0].f_d = 3.0;
  l.targets[1].f_d = -5.0;
  l.targets[2].x_d = Vec3(0, 0.01, 0);
  l.targets[3].x_d = Vec3(-0.2, 0.02, 0);
  l.contact_force = fw::ContactForce::kForceTaskAxes;
  l.force_axes = TwoForces::kForceAxes;
  return l;
}

TEST(GroundTruth, FirmwareErrorsOnThePlantStateForAnyForceAxis) {
  static_assert(TwoForces::kForceAxes == (fw::axis::kX | fw::axis::kZ));
  const RobotDescription desc = load_description(default_description_path());
  const auto T0 = dh_forward(desc, kQ0);
  const Vec3 tip0 = T0[7].block<3, 3>(0, 0) * desc.tool_tip_in_flange + T0[7].block<3, 1>(0, 3);
  PlantOptions po;
  po.platform.enabled = true;
  po.platform.top_center = tip0;  // touching
  Plant plant(desc, po);
  plant.reset(kQ0, Vec7::Zero());
  // Hold the arm against gravity and press the tool down and sideways onto the platform.
  Push p;
  p.link = 7;
  p.force = Vec3(3, -2, -20);
  p.t_start = 0;
  p.t_end = 10;
  p.ramp = 0;
  plant.set_pushes({p});
  GroundTruth gt(desc, two_forces_layout());
  const TaskLayout& l = gt.layout();
  for (int k = 0; k < 300; ++k) plant.step(static_gravity_torque(desc, plant.q()));
  const TruthSample& s = gt.update(plant);

  const Vec3 f = -plant.contact_force_on_tool();
  ASSERT_LT(f.z(), -10.0) << f.transpose();  // pressing down (robot on platform): a real contact
  ASSERT_GT(std::abs(f.x()) + std::abs(f.y()), 0.5) << f.transpose();  // and tangential force
  EXPECT_EQ(s.f_tip, f);
  // eq. 1 split on the force axes x and z, not "z" and not "task 0".
  EXPECT_EQ(s.f_intentional, Vec3(f.x(), 0, f.z()));
  EXPECT_EQ(s.task_error[0], Vec3(3.0 - f.x(), 0, 0));
  EXPECT_EQ(s.task_error[1], Vec3(-5.0 - f.z(), 0, 0));
  EXPECT_EQ(s.task_error[2], Vec3(0, 0.01 - plant.tool_tip().y(), 0));
  const Vec3 w = plant.frame(5).p;
  EXPECT_EQ(s.task_error[3], Vec3(-0.2 - w.x(), 0.02 - w.y(), 0));
  for (std::size_t i = 0; i < l.size(); ++i)
    EXPECT_EQ(s.task_error_norm[i], s.task_error[i].norm());
  // The accidental part (here the y friction) is in the true tau_ext, f_f is not.
  const Eigen::Matrix<double, 3, 7> J =
      plant.point_jacobian(7, desc.tool_tip_in_flange).topRows<3>();
  EXPECT_TRUE(s.tau_ext.isApprox(plant.tau_ext_pushes() + plant.tau_other_contacts() +
                                 J.transpose() * Vec3(0, f.y(), 0)));
  EXPECT_NEAR(s.contact_torque, (J.transpose() * s.f_intentional).norm(), 1e-12);
  EXPECT_EQ(s.quat.coeffs(), Eigen::Quaterniond::Identity().coeffs());  // no orientation task

  // Statistics and summary: one force block per force task, "force" = the first.
  Scenario sc;
  sc.name = "two_forces";
  sc.tasks.resize(4);
  for (std::size_t i = 0; i < 4; ++i) {
    sc.tasks[i].kind = i < 2 ? "force" : "position";
    sc.tasks[i].label = "task " + std::to_string(i);
  }
  RunStatistics st(make_windows(sc, 1.0), l, 1.0, kQ0);
  ControllerReply out;
  EXPECT_EQ(st.add(0.0, s, out), nullptr);
  EXPECT_EQ(st.add(0.001, s, out), nullptr);
  ASSERT_EQ(st.force().size(), 2u);
  EXPECT_EQ(st.force()[1].task, 1u);
  EXPECT_EQ(*st.force()[1].final_error, -5.0 - f.z());
  const RunOptions ro;
  const SummaryInput in{sc, ro, 1.0, 0.001,     1000,         2,       po,
                        l,  st, kQ0, plant.q(), std::nullopt, nullptr, 0.0};
  const json j = make_summary(in);
  EXPECT_EQ(j["tasks"][0]["force"]["axis"], "x");
  EXPECT_EQ(j["tasks"][1]["force"]["axis"], "z");
  EXPECT_EQ(j["tasks"][1]["force"]["f_d"].get<double>(), -5.0);
  EXPECT_FALSE(j["tasks"][2].contains("force"));
  EXPECT_EQ(j["force"], j["tasks"][0]["force"]);
  EXPECT_EQ(j["force"]["task"].get<int>(), 0);
  EXPECT_EQ(j["tasks"][0]["axes"], "x");
  EXPECT_EQ(j["result"]["status"], "ok");
  EXPECT_FALSE(j["result"]["complete"].get<bool>());  // 2 of 1000 steps
  EXPECT_EQ(j["tasks"][0]["windows"]["all"]["n"].get<long>(), 2);
  // The CSV has one column per force task.
  const std::string h = CsvWriter::header(l);
  EXPECT_NE(h.find(",task0_f,task1_f,task2_y,task3_x,task3_y,"), std::string::npos) << h;
}

// A transport that forwards to another and counts: what a bus transport looks like
// to the loop.
class CountingTransport final : public Transport {
 public:
  explicit CountingTransport(Transport& inner) : inner_(inner) {}
  std::string_view name() const override { return "counting"; }
  fw::Status start(const Measurement& m) override { return inner_.start(m); }
  const ControllerReply& cycle(const Measurement& m, double dt) override {
    ++cycles;
    return inner_.cycle(m, dt);
  }
  long cycles = 0;

 private:
  Transport& inner_;
};

class StopAt final : public StepSink {
 public:
  explicit StopAt(long k) : stop_(k) {}
  bool on_step(long k, double, const Measurement&, const ControllerReply& out,
               const Plant&) override {
    last_tau = out.tau;
    return k + 1 < stop_;
  }
  Vec7 last_tau = Vec7::Zero();

 private:
  long stop_;
};

TEST(ClosedLoop, AnotherTransportPlugsInWithoutChangingTheLoop) {
  Scenario sc = load_scenario(scenario_path("case3"));
  const RunOptions ro;
  const RobotDescription desc = load_robot(sc);
  auto run = [&](bool wrapped, long steps, long stop, long* cycles) {
    Plant plant(desc, plant_options(sc, desc, sc.dt));
    plant.reset(sc.q0, sc.qd0);
    plant.set_pushes(sc.pushes);
    ControllerSetup ctl = make_controller(sc, ro, sc.dt);
    CountingTransport counting(*ctl.transport);
    Transport& tr = wrapped ? static_cast<Transport&>(counting) : *ctl.transport;
    const Measurement first = plant.measure();
    start_controller(sc, tr, first, sc.dt);
    StopAt sink(stop);
    const long n = run_closed_loop(plant, tr, first, sc.dt, steps, sink);
    if (cycles) *cycles = counting.cycles;
    return std::make_pair(n, plant.q());
  };
  long cycles = 0;
  const auto direct = run(false, 2500, 1 << 30, nullptr);
  const auto wrapped = run(true, 2500, 1 << 30, &cycles);
  EXPECT_EQ(direct.first, 2500);
  EXPECT_EQ(cycles, 2500);
  EXPECT_EQ(direct.second, wrapped.second);  // bit for bit: the seam adds nothing
  // The sink stops the loop.
  const auto stopped = run(true, 2500, 40, &cycles);
  EXPECT_EQ(stopped.first, 40);
  EXPECT_EQ(cycles, 40);
}

}  // namespace
}  // namespace lwrctl::sim
