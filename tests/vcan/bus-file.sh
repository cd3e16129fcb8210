#!/usr/bin/env bash
# ctest vcan.bus_file_moves_drive (issue 20 item 2, "changing one drive's node-ID, encoder
# counts or bus in the files, and nothing else, moves that drive in the two-process
# test"): lwrctl-ctrl and `lwrctl-sim plant` take the drive data from the same bus file.
# In one VM boot, the shortened Case I of vcan.two_process twice, each under candump -L
# of the file's buses can0 + can1:
#   committed: neither program is given --bus: both read the committed
#              firmware/boards/linux/config/bus_two_fd.json (their default);
#   moved:     both get --bus with a copy of it that differs in joint 4 only: node-ID 4 ->
#              12, encoder counts per revolution 16384 -> 65536, bus 0 -> 1.
# Then on the host (check_bus_file.py): joint 4's frames (NMT, SDO, heartbeat, PDOs) with
# node-ID 12 on can1 only in the moved run and with 4 on can0 only in the committed one,
# its position TPDO four times the counts, and the controller's rows and the plant's task
# errors of the two runs against each other.
# Usage: bus-file.sh BUILD_DIR OUT_DIR
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=vm-common.sh
source "$here/vm-common.sh"
vm_setup "$1" "$2"
sim=$build/sim_host/lwrctl-sim
ctrl=$build/sim_host/lwrctl-ctrl

# The shortened Case I of vcan.two_process (the contact first, push A from 1.0 s for
# 1.2 s, 0.3 s more) and the moved bus file.
"$py" - "$src/sim_host/scenarios/case1.json" "$out/case1_vm.json" \
  "$src/firmware/boards/linux/config/bus_two_fd.json" "$out/bus_moved.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
a = dict(s["pushes"][0])
a.update(start=1.0, end=2.2, ramp=0.3)
s["pushes"] = [a]
s["intervals"] = [{"name": "I", "start": 0.0, "end": 1.0}, {"name": "A", "start": 1.0, "end": 2.2}]
s["duration"] = 2.5
s["name"] = s["name"] + "_vm"
json.dump(s, open(sys.argv[2], "w"), indent=1)
b = json.load(open(sys.argv[3]))
j4 = b["joints"][3]
assert (j4["node_id"], j4["encoder_counts_per_rev"], j4["bus"]) == (4, 16384, 0), j4
j4.update(node_id=12, encoder_counts_per_rev=65536, bus=1)
json.dump(b, open(sys.argv[4], "w"), indent=1)
PY

# The wall-clock options of vcan.two_process (a tenth of real time, raised timeouts, the
# feedback window: software emulation), given on the command line: they override the
# file's SYNC period and timeouts, the drive data stay the file's.
vm_guest_header can0 can1 >"$out/guest.sh"
cat >>"$out/guest.sh" <<GUEST
common="--sdo-timeout-ms 500 --heartbeat-timeout-ms 500 --period-ms 10 --feedback-window-us 500000"
for run in committed moved; do
  [[ \$run == moved ]] && bus="--bus $out/bus_moved.json" || bus=""
  chrt -f 60 candump -r 8388608 -L can0 can1 >\$run.candump.log &
  cdpid=\$!
  "$sim" plant "$out/case1_vm.json" \$bus --out \$run/plant --no-plots --rt-priority 70 >\$run.plant.txt 2>&1 &
  pl=\$!
  wait_for "powered on" \$run.plant.txt || echo "guest: the plant did not start"
  "$ctrl" "$out/case1_vm.json" \$bus \$common --out \$run/ctrl >\$run.ctrl.txt 2>&1
  echo "\$run ctrl rc=\$?" >>rc.txt
  wait \$pl; echo "\$run plant rc=\$?" >>rc.txt
  # candump (below the programs' priorities) may still be reading its backlog: until the
  # controller's final NMT stop is written, at most 5 s.
  for i in \$(seq 50); do grep -q " 000#0200" \$run.candump.log && break; sleep 0.1; done
  sleep 0.5
  kill -INT \$cdpid
  wait \$cdpid
done
cat *.ctrl.txt *.plant.txt
exit 0
GUEST
vm_run 600
exec "$py" "$here/check_bus_file.py" "$out"
