#!/usr/bin/env bash
# The Cortex-M7 collision test (issues 19 and 23): builds the collision image
# (firmware/boards/mps2-an500, LWRCTL_BOARD_CASE 4: Case III with the collision pipeline on,
# on the collision run's recorded inputs) in the cross build dir of run-cortex-m7.sh, checks
# its symbols as that test does, runs it under qemu-system-arm -icount shift=0, compares it
# with the host's run (compare_runs.py, case C: the same modes, flags and 1e-12), then
# collision_cost.py: instructions, divisions and square roots per cycle, the share of 1 ms
# at 600 MHz by docs/boards.md's model, free and event cycles; fails above 30 %.
#   run-cortex-m7-collision.sh CROSS_BUILD_DIR RECORDED_DIR HOST_REPLAY OUT_DIR
# Exit 77 (ctest: skipped) with the reason where a tool is missing.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
bdir=$1 recorded=$2 host_replay=$3 out=$4
jobs=${LWRCTL_CROSS_JOBS:-2}
mkdir -p "$out"

me=run-cortex-m7-collision
# shellcheck source=cortex-m7-common.sh
source "$src/tests/boards/cortex-m7-common.sh"
m7_require_tools arm-none-eabi-g++ arm-none-eabi-nm arm-none-eabi-objdump
[[ -f "$recorded/recorded_collision.hpp" ]] || { echo "run-cortex-m7-collision: no $recorded/recorded_collision.hpp"; exit 1; }

# The same build dir and cache checks as run-cortex-m7.sh.
m7_configure
cmake --build "$bdir" -j "$jobs" --target lwrctl_board_an500_collision
elf=$(find "$bdir" -name "lwrctl_board_an500_collision.elf" -print -quit)

m7_check_symbols "$elf" || exit 1

"$host_replay" 4 >"$out/host_collision.txt"
rc=0
m7_run "$elf" "$out/board_collision.txt" "$out/board_collision.err" || rc=$?
if [[ $rc -ne 0 ]]; then
  tail -5 "$out/board_collision.txt" "$out/board_collision.err"
  echo "run-cortex-m7-collision: qemu exit $rc"
  exit 1
fi
status=0
/usr/bin/python3 "$src/tests/boards/compare_runs.py" --host "$out/host_collision.txt" \
  --board "$out/board_collision.txt" --case C --elf "$elf" --json "$out/compare.json" || status=1
# The per-cycle collision lines must agree too (class, fitted, link, reacting).
if ! diff <(grep '^x ' "$out/host_collision.txt") <(grep '^x ' "$out/board_collision.txt") >/dev/null; then
  echo "run-cortex-m7-collision: the collision lines (class, fit, link) differ from the host's"
  status=1
fi
/usr/bin/python3 "$src/tests/boards/collision_cost.py" --board "$out/board_collision.txt" --elf "$elf" \
  --json "$out/cost.json" || status=1
exit $status
