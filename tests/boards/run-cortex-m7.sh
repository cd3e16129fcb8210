#!/usr/bin/env bash
# The Cortex-M7 board test (issue 11): builds the mps2-an500 images of the three paper cases
# (firmware/boards/mps2-an500, cortex-m7 toolchain, in the cross build dir that the symbol
# check scripts/check-embedded-symbols.sh also uses), checks that the linked images define
# no heap, stdio or exception runtime, runs each under
#   qemu-system-arm -M mps2-an500 -icount shift=0 -semihosting-config enable=on,target=native
# (semihosting output into a file) and compares its output with the host's run of the same recorded inputs
# (compare_runs.py: 1e-12 relative, the same modes and flags; docs/boards.md).
#   run-cortex-m7.sh CROSS_BUILD_DIR RECORDED_DIR HOST_REPLAY OUT_DIR
# Exit 77 (ctest: skipped) with the reason where a tool is missing.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
bdir=$1 recorded=$2 host_replay=$3 out=$4
jobs=${LWRCTL_CROSS_JOBS:-2}
mkdir -p "$out"

me=run-cortex-m7
# shellcheck source=cortex-m7-common.sh
source "$src/tests/boards/cortex-m7-common.sh"
m7_require_tools arm-none-eabi-g++ arm-none-eabi-nm arm-none-eabi-size
m7_configure
cmake --build "$bdir" -j "$jobs" --target lwrctl_board_an500_case1 lwrctl_board_an500_case2 lwrctl_board_an500_case3

# The linked images: no allocator, no stdio, no exception runtime, no syscalls.
status=0
for c in 1 2 3; do
  m7_check_symbols "$(find "$bdir" -name "lwrctl_board_an500_case$c.elf" -print -quit)" || status=1
done
[[ $status -eq 0 ]] || exit 1

names=(I II III)
for c in 1 2 3; do
  name=${names[$((c - 1))]}
  elf=$(find "$bdir" -name "lwrctl_board_an500_case$c.elf" -print -quit)
  "$host_replay" "$c" >"$out/host_case$c.txt"
  start=$(date +%s.%N)
  rc=0
  m7_run "$elf" "$out/board_case$c.txt" "$out/board_case$c.err" || rc=$?
  wall=$(awk -v s="$start" -v e="$(date +%s.%N)" 'BEGIN{printf "%.1f", e - s}')
  echo "run-cortex-m7: case $name: qemu exit $rc, $wall s"
  if [[ $rc -ne 0 ]]; then
    tail -5 "$out/board_case$c.txt" "$out/board_case$c.err"
    status=1
    continue
  fi
  /usr/bin/python3 "$src/tests/boards/compare_runs.py" --host "$out/host_case$c.txt" \
    --board "$out/board_case$c.txt" --case "$name" --elf "$elf" --json "$out/case$c.json" || status=1
done
/usr/bin/python3 "$src/tests/boards/stack_usage.py" "$bdir" >"$out/stack_usage.txt" || status=1
cat "$out/stack_usage.txt"
exit $status
