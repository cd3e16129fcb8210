#pragma once
// The closed loop itself: plant -> transport -> controller -> plant, nothing else.
// What happens with each cycle (ground truth, statistics, CSV) is the sink's business.
#include "lwrctl/sim/plant.hpp"
#include "lwrctl/sim/transport.hpp"

namespace lwrctl::sim {

class StepSink {
 public:
  virtual ~StepSink() = default;
  // Called after cycle k (time t = k dt): m is the measurement the controller got,
  // out its reply, plant the state after applying out.tau for dt. Returns false to
  // stop the run after this cycle.
  virtual bool on_step(long k, double t, const Measurement& m, const ControllerReply& out,
                       const Plant& plant) = 0;
};

// Runs up to `steps` cycles of dt starting from the measurement `first` (the one the
// controller was started with). Returns the number of cycles run.
long run_closed_loop(Plant& plant, Transport& transport, const Measurement& first, double dt,
                     long steps, StepSink& sink);

}  // namespace lwrctl::sim
