#pragma once
// Independent reference for the generated model: an Orocos KDL chain built at run time
// from the same parameter file (model/lwr4.json), plus seeded random states within the
// joint limits. Host-only (tests, benchmarks, the model report).
#include <array>
#include <random>
#include <string>

#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>

#include "lwrctl/model/types.hpp"

namespace lwrctl::test {

struct KdlModel {
  KDL::Chain chain;        // 7 revolute DH segments with their inertias
  KDL::Chain chain_wrist;  // segments 1..5: tip = origin of DH frame 5 (the wrist point)
  KDL::Chain chain_tool;   // 7 segments + a fixed segment to the tool tip
  KDL::Vector gravity;
  model::Vec3 tool_tip_in_flange;
  model::Vec7 q_max, qd_max;
};

// Parses the parameter file with nlohmann-json; aborts the test program on a malformed file.
KdlModel load_kdl_model(const std::string& json_path);

// Path of model/lwr4.json (compile definition of the reference library).
std::string model_params_path();

struct State {
  model::Vec7 q, qd, qdd;
};

// Uniform within the position and velocity limits; qdd uniform in +-qdd_range.
class StateSampler {
 public:
  StateSampler(const KdlModel& m, std::uint64_t seed, double qdd_range = 10.0)
      : q_max_(m.q_max), qd_max_(m.qd_max), qdd_range_(qdd_range), rng_(seed) {}
  State next();

 private:
  model::Vec7 q_max_, qd_max_;
  double qdd_range_;
  std::mt19937_64 rng_;
};

// Eigen <-> KDL helpers.
model::Mat7 to_eigen(const KDL::JntSpaceInertiaMatrix& m);

}  // namespace lwrctl::test
