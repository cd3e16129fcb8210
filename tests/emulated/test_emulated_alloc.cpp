// Zero heap per cycle: 100 cycles of the hal facade against the 7 emulated drives and
// the sensor (every SYNC, RPDO, TPDO, heartbeat of the nodes) allocate nothing. The
// heap is used at set-up only (the dictionaries). Separate executable: it links the
// process-wide allocation counter.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "emu_rig.hpp"

using namespace emu_test;

TEST(EmulatedAlloc, NoHeapPerCycle) {
  Rig r;
  r.tool.nmt(c301::NmtCommand::kStart, 8);
  r.bring_up();
  r.force.force = {1.0, -2.0, 3.0};
  std::size_t errors = 0;
  {
    lwrctl::test::AllocationScope scope;
    for (int k = 0; k < 100; ++k) {
      r.now += kMs;
      (void)r.bus.deliver(r.now);
      errors += r.jd.read(r.now, r.fb) != hal::Status::kOk ? 1u : 0u;
      r.torque.fill(0.01 * k);
      errors += r.jd.write(r.now, r.torque) != hal::Status::kOk ? 1u : 0u;
      (void)r.bus.deliver(r.now + kMs / 4);
      r.rack.step(r.now + kMs / 4);
      std::array<can::Frame, 64> sink{};
      while (r.tool.port->poll(sink) == sink.size()) {
      }
    }
    EXPECT_EQ(scope.allocations(), 0u) << lwrctl::test::allocation_counter_mechanism();
  }
  EXPECT_EQ(errors, 0u);
  EXPECT_EQ(r.jd.state(), hal::DrivesState::kActive);
  EXPECT_GE(r.drives[0]->syncs_seen(), 100u);
}
