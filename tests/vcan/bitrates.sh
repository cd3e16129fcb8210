#!/usr/bin/env bash
# ctest vcan.board_bitrates_on_vcan (issue 20 item 2, the bit rates of the bus file):
# lwrctl-board reads each interface back over rtnetlink before it opens a bus; a virtual
# interface has no bit timing, so on the VM's vcan buses it must print, per interface,
# that the bit rates were not checked (without --set-bitrates) or not set (with it), and
# go on: its communication test against `lwrctl-sim plant` runs to its verdict, exit 0
# (the plant's exit is not checked: at zero torque the simulated arm sags out of its limits),
# and ctrl_summary.json records the interfaces as read (kind vcan). A third run names an
# interface that is not CAN (lo): exit 7 naming it, before anything is opened.
# In one VM boot (run-in-vm.sh); the checks on the host (check_bitrates.sh, which also
# runs alone on a saved OUT_DIR).
#   bitrates.sh BUILD_DIR OUT_DIR
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=vm-common.sh
source "$here/vm-common.sh"
vm_setup "$1" "$2"
sim=$build/sim_host/lwrctl-sim
board=$build/firmware/boards/linux/lwrctl-board

# The committed bus file with its wall-clock values raised for software emulation, as in
# vcan.board_aarch64_matches_x86: SYNC every 10 ms, SDO and heartbeat timeouts 10 s.
"$py" - "$src/firmware/boards/linux/config/bus_two_fd.json" "$out/bus_vm.json" <<'PY'
import json, sys
b = json.load(open(sys.argv[1]))
b.update(sync_period_ms=10.0, sdo_timeout_ms=10000, heartbeat_timeout_ms=10000)
json.dump(b, open(sys.argv[2], "w"), indent=1)
PY

vm_guest_header can0 can1 >"$out/guest.sh"
cat >>"$out/guest.sh" <<GUEST
for run in check set; do
  [[ \$run == set ]] && opt=--set-bitrates || opt=
  "$sim" plant --can can0,can1 case1 --duration 0.3 --out \$run/plant --no-plots --rt-priority 70 \
    --sync-timeout 30 --startup-timeout 60 >\$run.plant.txt 2>&1 &
  pl=\$!
  wait_for "powered on" \$run.plant.txt || echo "guest: the plant did not start"
  "$board" --bus "$out/bus_vm.json" --communication-test --duration 0.3 --feedback-window-us 500000 \
    \$opt --out \$run/board >\$run.board.txt 2>&1
  echo "\$run board rc=\$?" >>rc.txt
  wait \$pl; echo "\$run plant rc=\$?" >>rc.txt
done
"$board" --bus "$out/bus_vm.json" --can lo,can1 --communication-test --duration 0.3 --out notcan >notcan.board.txt 2>&1
echo "notcan board rc=\$?" >>rc.txt
ip -d link show can0 >ip_link_can0.txt 2>&1
cat *.board.txt
exit 0
GUEST
vm_run 600
exec "$here/check_bitrates.sh" "$out"
