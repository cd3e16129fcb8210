#!/usr/bin/env bash
# ctest vcan.board_aarch64_matches_x86 (issue 20 item 3): the cross-built aarch64 board
# program lwrctl-board, run under qemu-user (qemu-aarch64-static) inside the vcan VM,
# against `lwrctl-sim plant` over two CAN FD buses, with the committed configuration files
# (firmware/boards/linux/config/: the bus file, the Case I controller file); the same run
# with the host's x86-64 lwrctl-board; the two runs' controller rows and plant
# trajectories compared row for row, exactly (docs/vcan.md "The aarch64 board program
# against the plant").
#
#   board-aarch64.sh BUILD_DIR OUT_DIR
#
# The aarch64 binary is built here, incrementally, in BUILD_DIR/aarch64-check (the cross
# build of boards.aarch64_qemu_user_unit_tests_and_replay, the same configuration; a lock
# keeps the two tests from building it at once); LWRCTL_BOARD_AARCH64=FILE runs FILE
# instead (another aarch64 build of it) and builds nothing. Exit 77 (ctest: skipped)
# with the reason when the cross compiler, qemu-user or the VM's inputs are missing;
# otherwise it runs.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=vm-common.sh
source "$here/vm-common.sh"
vm_setup "$1" "$2"
sim=$build/sim_host/lwrctl-sim
board_x86=$build/firmware/boards/linux/lwrctl-board
cross=$build/aarch64-check
board_a64=$cross/firmware/boards/linux/lwrctl-board
config=$src/firmware/boards/linux/config

command -v aarch64-linux-gnu-g++ >/dev/null ||
  { echo "SKIPPED: aarch64-linux-gnu-g++ not found (scripts/deps test installs g++-aarch64-linux-gnu)"; exit 77; }
qemu=$(command -v qemu-aarch64-static || true)
# Called by its path: the guest runs the host's root in a chroot, with no binfmt handler
# registered for aarch64 there.
[[ -n "$qemu" ]] || { echo "SKIPPED: qemu-aarch64-static not found (scripts/deps test installs qemu-user-static)"; exit 77; }
[[ -f /usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1 && -f /usr/aarch64-linux-gnu/lib/libstdc++.so.6 ]] ||
  { echo "SKIPPED: no aarch64 libc / libstdc++ in /usr/aarch64-linux-gnu (g++-aarch64-linux-gnu brings them)"; exit 77; }
# shellcheck source=vm-lib.sh
source "$here/vm-lib.sh"
vm_find_inputs || { echo "SKIPPED: $vm_skip_reason"; exit 77; }

# 1. The aarch64 board program (configured as tests/boards/run-aarch64.sh does).
if [[ -n "${LWRCTL_BOARD_AARCH64:-}" ]]; then
  board_a64=$LWRCTL_BOARD_AARCH64
else
  recorded=$build/tests/boards/recorded
  mkdir -p "$cross"
  exec {lock}>"$cross.lock"
  flock "$lock"
  if [[ ! -f "$cross/build.ninja" || ! -f "$cross/CMakeCache.txt" ]] ||
     ! grep -q "^LWRCTL_BOARD_INPUTS_DIR:PATH=$recorded\$" "$cross/CMakeCache.txt" ||
     ! grep -q "^CMAKE_CXX_FLAGS:.*aarch64-unfused-neon.h" "$cross/CMakeCache.txt"; then
    rm -f "$cross/CMakeCache.txt"  # the toolchain's flags reach the cache at the first configure only
    cmake -S "$src" -B "$cross" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/aarch64-linux-gnu.cmake" \
      -DCMAKE_BUILD_TYPE=Release -DLWRCTL_HOST=OFF -DLWRCTL_CROSS_TESTS=ON -DLWRCTL_BOARD_INPUTS_DIR="$recorded" \
      >"$out/cross-configure.log" 2>&1 || { cat "$out/cross-configure.log"; echo "FAIL: cross configure failed"; exit 1; }
  fi
  nice -n 10 cmake --build "$cross" -j "${LWRCTL_CROSS_JOBS:-2}" --target lwrctl-board >"$out/cross-build.log" 2>&1 ||
    { tail -40 "$out/cross-build.log"; echo "FAIL: cross build of lwrctl-board failed"; exit 1; }
  flock -u "$lock"
fi
aarch64-linux-gnu-readelf -h "$board_a64" | grep -q AArch64 ||
  { echo "FAIL: $board_a64 is not an aarch64 executable"; exit 1; }
# The exact comparison needs the same IEEE operations as the x86-64 build, which has no
# FMA: no fused multiply-add in the program (-ffp-contract=off and the toolchain's
# aarch64-unfused-neon.h; the build as it was before the header had 1265). Printed, and
# a failure, for the test's own build only (LWRCTL_BOARD_AARCH64 may name another).
fused=$(aarch64-linux-gnu-objdump -d --no-show-raw-insn "$board_a64" |
  grep -cE $'\t(fmla|fmls|fmadd|fmsub|fnmadd|fnmsub)\b' || true)
echo "aarch64 lwrctl-board: $fused fused multiply-add instructions"
[[ -n "${LWRCTL_BOARD_AARCH64:-}" || "$fused" == 0 ]] ||
  { echo "FAIL: the aarch64 build fuses multiply-adds: its torques will differ from x86-64's in the last bits"; exit 1; }

# 2. The socket options qemu-user cannot pass on (qemu-user/can_sockopt_preload.c): an
#    aarch64 LD_PRELOAD library and its x86-64 helper, built here.
warn=(-Wall -Wextra -Wconversion -Werror -O2)
aarch64-linux-gnu-gcc "${warn[@]}" -shared -fPIC -o "$out/can_sockopt_preload.so" \
  "$here/qemu-user/can_sockopt_preload.c" -ldl
cc "${warn[@]}" -o "$out/can_sockopt_helper" "$here/qemu-user/can_sockopt_helper.c"

# 3. The inputs of the two runs. The plant: the shortened Case I of vcan.two_process (the
#    contact first, push A from 1.0 s for 1.2 s, 0.3 s more). The controller file: the
#    committed one. The bus file: the committed one with its three wall-clock values
#    raised for software emulation: SYNC period 10 ms instead of 1 ms (as vcan.two_process
#    runs lwrctl-ctrl), SDO and heartbeat timeouts 10 s. Under qemu-user, code runs slowly
#    the first time (TCG translates it, inside the VM's own TCG): measured 2026-12-24, the
#    controller's start and its first step took 1.5 s between two SYNCs (the plant's
#    nodes, which send heartbeats only when a frame arrives, were then "lost" after 500 ms,
#    and the plant's SYNC timeout of 1 s ended its run), and with the host busy the first
#    SDO answer came later than 2 s. The plant gets --sync-timeout 30 and
#    --startup-timeout 180 for the same reason.
#    Node-IDs, buses, drive data, torque object, FD and interfaces (can0, can1: the guest
#    names its vcan buses so) are the file's. The controller's dt (1 ms) is the controller
#    file's: the plant is paced by SYNC, so simulated time is the cycle count times dt
#    whatever the wall period.
"$py" - "$src/sim_host/scenarios/case1.json" "$out/case1_vm.json" "$config/bus_two_fd.json" "$out/bus_vm.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
a = dict(s["pushes"][0])
a.update(start=1.0, end=2.2, ramp=0.3)
s["pushes"] = [a]
s["intervals"] = [{"name": "I", "start": 0.0, "end": 1.0}, {"name": "A", "start": 1.0, "end": 2.2}]
s["duration"] = 2.5
s["csv_every"] = 1  # every cycle in timeseries.csv (default: every second one)
s["name"] = s["name"] + "_vm"
json.dump(s, open(sys.argv[2], "w"), indent=1)
b = json.load(open(sys.argv[3]))
b.update(sync_period_ms=10.0, sdo_timeout_ms=10000, heartbeat_timeout_ms=10000)
json.dump(b, open(sys.argv[4], "w"), indent=1)
PY

vm_guest_header can0 can1 >"$out/guest.sh"
cat >>"$out/guest.sh" <<GUEST
# Without the preload library: how qemu-user alone fares with the port (printed by the
# check, not asserted: a later QEMU may translate the options).
"$qemu" -L /usr/aarch64-linux-gnu "$board_a64" --bus "$out/bus_vm.json" --communication-test \
  --duration 0.1 --out no_preload >no_preload.txt 2>&1
echo "no-preload board rc=\$?" >>rc.txt
for arch in x86_64 aarch64; do
  if [[ \$arch == x86_64 ]]; then
    run=("$board_x86")
  else
    run=("$qemu" -L /usr/aarch64-linux-gnu -E LD_PRELOAD="$out/can_sockopt_preload.so" "$board_a64")
  fi
  "$sim" plant --can can0,can1 "$out/case1_vm.json" --out \$arch/plant --no-plots --rt-priority 70 --sync-timeout 30 --startup-timeout 180 >\$arch.plant.txt 2>&1 &
  pl=\$!
  wait_for "powered on" \$arch.plant.txt || echo "guest: the plant did not start"
  LWRCTL_SOCKOPT_HELPER="$out/can_sockopt_helper" "\${run[@]}" --bus "$out/bus_vm.json" \
    --controller "$config/controller_case1.json" --duration 2.5 --feedback-window-us 500000 \
    --out \$arch/board >\$arch.board.txt 2>&1
  echo "\$arch board rc=\$?" >>rc.txt
  wait \$pl; echo "\$arch plant rc=\$?" >>rc.txt
done
cat *.board.txt *.plant.txt
exit 0
GUEST
vm_run 1500
exec "$py" "$here/check_board_aarch64.py" "$out"
