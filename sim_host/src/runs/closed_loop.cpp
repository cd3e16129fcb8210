#include "runs/closed_loop.hpp"

namespace lwrctl::sim {

long run_closed_loop(Plant& plant, Transport& transport, const Measurement& first, double dt,
                     long steps, StepSink& sink) {
  Measurement m = first;
  for (long k = 0; k < steps; ++k) {
    const double t = static_cast<double>(k) * dt;
    const ControllerReply& out = transport.cycle(m, dt);
    plant.step(out.tau);
    if (!sink.on_step(k, t, m, out, plant)) return k + 1;
    m = plant.measure();
  }
  return steps;
}

}  // namespace lwrctl::sim
