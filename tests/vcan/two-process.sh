#!/usr/bin/env bash
# ctest vcan.two_process (issue 10): the controller (lwrctl-ctrl) and the plant with
# its drives (lwrctl-sim plant) as two processes that talk only over vcan0 + vcan2 (the
# arm's two CAN FD buses) inside the VM, against the in-process canopen run of the same
# scenario on the host. In one boot:
#   1. a short lifecycle run with candump -L recording both buses, cansend injecting a
#      wrong-length TPDO and an EMCY once the drives run;
#   2. SIGINT to the controller in the middle of a run;
#   3. the shortened Cases I, II and III (push A) closed loop;
#   4. the plant alone: its start-up timeout (exit 10);
#   5. the board program lwrctl-board: its communication test and its hold run.
# Then on the host: the bus record against the expected COB-IDs, formats and buses, the
# controller's reaction to the injected frames, and the task errors of the two-process
# run against the in-process run (docs/vcan.md states the tolerance and why).
# Usage: two-process.sh BUILD_DIR OUT_DIR
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=vm-common.sh
source "$here/vm-common.sh"
vm_setup "$1" "$2"
sim=$build/sim_host/lwrctl-sim
ctrl=$build/sim_host/lwrctl-ctrl
board=$build/firmware/boards/linux/lwrctl-board

# The shortened cases: push A (Case I: after the contact, from 1.0 s; Cases II and III
# from 0.5 s) for 1.2 s, then 0.3 s more.
cases="case1 case2 case3"
for c in $cases; do
  "$py" - "$here/../../sim_host/scenarios/$c.json" "$out/${c}_vm.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
t0 = 1.0 if s["stack"] == "CaseI" else 0.5  # Case I: the contact first
a = dict(s["pushes"][0])
a.update(start=t0, end=t0 + 1.2, ramp=0.3)
s["pushes"] = [a]
s["intervals"] = [{"name": "I", "start": 0.0, "end": t0}, {"name": "A", "start": t0, "end": t0 + 1.2}]
s["duration"] = t0 + 1.5
s["name"] = s["name"] + "_vm"
json.dump(s, open(sys.argv[2], "w"), indent=1)
PY
  # The in-process reference (the same firmware, facade and emulated nodes on the InprocBus).
  "$sim" run "$out/${c}_vm.json" --transport canopen --out "$out/$c/inproc" --no-plots >"$out/$c.inproc.txt" 2>&1 ||
    { cat "$out/$c.inproc.txt"; echo "FAIL: the in-process canopen run of $c failed"; exit 1; }
done

# The VM's part. The controller's loop every 10 ms of wall time for 1 ms of simulated
# time (the plant is paced by SYNC, so simulated time is the same), waiting up to 500 ms
# for each cycle's feedback: software emulation stalls for tens of ms when the host
# deschedules QEMU, and this test is about the protocol and the loop's arithmetic, not
# timing (a late frame would make the firmware hold its torque, a different run: the
# stale-data reaction has its own tests on the in-process bus). The facade's timeouts
# are raised for the same stalls; the plant at SCHED_FIFO below the controller (on real
# hardware they are separate machines).
vm_guest_header >"$out/guest.sh"
cat >>"$out/guest.sh" <<GUEST
common="--sdo-timeout-ms 500 --heartbeat-timeout-ms 500 --period-ms 10 --feedback-window-us 500000"

# 1. Lifecycle with candump and cansend.
# candump at real-time priority with a large socket buffer: at the normal priority it
# loses frames behind the two SCHED_FIFO programs on the one vCPU.
chrt -f 60 candump -r 8388608 -L vcan0 vcan2 >candump.log &
cdpid=\$!
"$sim" plant --can vcan0,vcan2 case1 --duration 1 --out life_plant --no-plots --rt-priority 70 >life_plant.txt 2>&1 &
pl=\$!
wait_for "powered on" life_plant.txt || echo "guest: the plant did not start"
# Injected once the controller's first frame (NMT, 0x000) is on vcan0, during its
# configuration: a TPDO1 of joint 1 two bytes long (malformed: the mapping has 6) and an
# EMCY of joint 1 (0x1000 generic, register 0x01).
timeout 60 candump -n 1 vcan0,000:7FF >/dev/null &
first=\$!
"$ctrl" --can vcan0,vcan2 case1 --duration 1 \$common --out life_ctrl >life_ctrl.txt 2>&1 &
ct=\$!
wait \$first || echo "guest: no frame of the controller seen"
cansend vcan0 181##50102
cansend vcan0 081#0010010000000000
wait \$ct; echo "life ctrl rc=\$?" >>rc.txt
wait \$pl; echo "life plant rc=\$?" >>rc.txt
# candump (below the two programs' priorities) may still be reading its backlog: wait
# until it has written the controller's final NMT stop (checked on the host), at most 5 s.
for i in \$(seq 50); do grep -q " 000#0200" candump.log && break; sleep 0.1; done
sleep 0.5
kill -INT \$cdpid  # candump ends cleanly on SIGINT and flushes its output
wait \$cdpid

# 2. SIGINT to the controller mid-run: disable, NMT stop, exit 9; the plant sees the
#    drives leave operation enabled (exit 7).
"$sim" plant --can vcan0,vcan2 case1 --duration 5 --out int_plant --no-plots --rt-priority 70 >int_plant.txt 2>&1 &
pl=\$!
wait_for "powered on" int_plant.txt || echo "guest: the plant did not start"
"$ctrl" --can vcan0,vcan2 case1 --duration 5 \$common --out int_ctrl >int_ctrl.txt 2>&1 &
ct=\$!
wait_for "running" int_ctrl.txt || echo "guest: the controller did not start running"
sleep 1
kill -INT \$ct
wait \$ct; echo "int ctrl rc=\$?" >>rc.txt
wait \$pl; echo "int plant rc=\$?" >>rc.txt

# 3. The shortened cases, both processes, no recorder beside them.
for c in $cases; do
  "$sim" plant --can vcan0,vcan2 "$out/\${c}_vm.json" --out \$c/plant --no-plots --rt-priority 70 >\$c.plant.txt 2>&1 &
  pl=\$!
  wait_for "powered on" \$c.plant.txt || echo "guest: the plant did not start"
  "$ctrl" --can vcan0,vcan2 "$out/\${c}_vm.json" \$common --out \$c/ctrl >\$c.ctrl.txt 2>&1
  echo "\$c ctrl rc=\$?" >>rc.txt
  wait \$pl; echo "\$c plant rc=\$?" >>rc.txt
done
# 5. The board program (issue 20, firmware/boards/linux): its communication test (zero
#    torque: the simulated arm sags, the plant's exit is not checked) and its hold run.
for m in comm hold; do
  [[ \$m == comm ]] && mode=--communication-test || mode="--stack case1"
  "$sim" plant --can vcan0,vcan2 case1 --duration 0.3 --out board_\${m}_plant --no-plots --rt-priority 70 >board_\${m}_plant.txt 2>&1 &
  pl=\$!
  wait_for "powered on" board_\${m}_plant.txt || echo "guest: the plant did not start"
  "$board" --can vcan0,vcan2 \$mode --duration 0.3 \$common --out board_\$m >board_\$m.txt 2>&1
  echo "board \$m rc=\$?" >>rc.txt
  wait \$pl; echo "board \$m plant rc=\$?" >>rc.txt
done
# 4. A plant without a controller: the start-up timeout, exit 10.
"$sim" plant --can vcan0,vcan2 case1 --duration 1 --out alone_plant --no-plots --startup-timeout 2 >alone_plant.txt 2>&1
echo "alone plant rc=\$?" >>rc.txt
cat life_ctrl.txt life_plant.txt int_ctrl.txt int_plant.txt *.ctrl.txt *.plant.txt board_*.txt alone_plant.txt
exit 0
GUEST
vm_run 540

exec "$py" "$here/check_two_process.py" "$out"
