#!/usr/bin/env bash
# ctest vcan.two_process_case1 (issue 10): the controller (lwrctl-ctrl) and the plant with
# its drives (lwrctl-sim plant) as two processes that talk only over vcan0 + vcan2 (the
# arm's two CAN FD buses) inside the VM, against the in-process canopen run of the same
# scenario on the host. In one boot:
#   1. a short lifecycle run with candump -L recording both buses, cansend injecting a
#      wrong-length TPDO and an EMCY once the drives run;
#   2. the shortened Case I (contact, then push A) closed loop.
# Then on the host: the bus record against the expected COB-IDs, formats and buses, the
# controller's reaction to the injected frames, and the task errors of the two-process
# run against the in-process run (docs/vcan.md states the tolerance and why).
# Usage: two-process.sh BUILD_DIR OUT_DIR
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "$1" && pwd)
out=$2
rm -rf "$out"
mkdir -p "$out"
out=$(cd "$out" && pwd)
sim=$build/sim_host/lwrctl-sim
ctrl=$build/sim_host/lwrctl-ctrl
py=/usr/bin/python3
[[ -x $py ]] || py=python3

# The shortened Case I: contact, then push A (the upper arm, sideways) from 1.0 s.
"$py" - "$here/../../sim_host/scenarios/case1.json" "$out/case1_vm.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
a = dict(s["pushes"][0])
a.update(start=1.0, end=2.2, ramp=0.3)
s["pushes"] = [a]
s["intervals"] = [{"name": "I", "start": 0.0, "end": 1.0}, {"name": "A", "start": 1.0, "end": 2.2}]
s["duration"] = 2.5
s["name"] = "case1_vm"
json.dump(s, open(sys.argv[2], "w"), indent=1)
PY

# The in-process reference (the same firmware, facade and emulated nodes on the InprocBus).
"$sim" run "$out/case1_vm.json" --transport canopen --out "$out/inproc" --no-plots >"$out/inproc.txt" 2>&1 ||
  { cat "$out/inproc.txt"; echo "FAIL: the in-process canopen run failed"; exit 1; }

# The VM's part. Wall-clock period 20 ms for 1 ms of simulated time (software emulation
# cannot carry the two processes at 1 kHz; the plant is paced by SYNC, so simulated
# time is the same), feedback window 15 ms, the facade's timeouts raised for the VM's
# stalls; the plant at SCHED_FIFO below the controller (on real hardware they are
# separate machines).
cat >"$out/guest.sh" <<GUEST
#!/bin/bash
set -u
cd "$out"
common="--sdo-timeout-ms 500 --heartbeat-timeout-ms 500 --period-ms 20 --feedback-window-us 15000"
wait_for() { for i in \$(seq 300); do grep -q "\$1" "\$2" 2>/dev/null && return 0; sleep 0.1; done; return 1; }

# 1. Lifecycle with candump and cansend.
candump -L vcan0 vcan2 >candump.log &
cdpid=\$!
"$sim" plant --can vcan0,vcan2 case1 --duration 0.3 --out life_plant --no-plots --rt-priority 70 >life_plant.txt 2>&1 &
pl=\$!
wait_for "powered on" life_plant.txt || echo "guest: the plant did not start"
"$ctrl" --can vcan0,vcan2 case1 --duration 0.3 \$common --out life_ctrl >life_ctrl.txt 2>&1 &
ct=\$!
# Once the drives run (FD TPDOs of joint 1 on vcan0): a TPDO1 of joint 1 two bytes long
# (malformed: the mapping has 6) and an EMCY of joint 1 (0x1000 generic, register 0x01).
wait_for "vcan0 181##" candump.log || echo "guest: no TPDO of joint 1 seen"
cansend vcan0 181##50102
cansend vcan0 081#0010010000000000
wait \$ct; echo "life ctrl rc=\$?" >>rc.txt
wait \$pl; echo "life plant rc=\$?" >>rc.txt
sleep 0.2
kill \$cdpid

# 2. The shortened Case I, both processes, no recorder beside them.
"$sim" plant --can vcan0,vcan2 "$out/case1_vm.json" --out plant --no-plots --rt-priority 70 >plant.txt 2>&1 &
pl=\$!
wait_for "powered on" plant.txt || echo "guest: the plant did not start"
"$ctrl" --can vcan0,vcan2 "$out/case1_vm.json" \$common --out ctrl >ctrl.txt 2>&1
echo "case ctrl rc=\$?" >>rc.txt
wait \$pl; echo "case plant rc=\$?" >>rc.txt
cat life_ctrl.txt life_plant.txt ctrl.txt plant.txt
exit 0
GUEST
chmod +x "$out/guest.sh"
set +e
"$here/run-in-vm.sh" --image "$build/vcan-vm" --out "$out" --timeout 420 -- "$out/guest.sh"
rc=$?
set -e
[[ $rc -eq 77 ]] && exit 77
[[ $rc -eq 0 ]] || { echo "FAIL: the VM run failed (rc $rc)"; exit 1; }

exec "$py" "$here/check_two_process.py" "$out"
