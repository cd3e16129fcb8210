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

for tool in arm-none-eabi-g++ arm-none-eabi-nm arm-none-eabi-size qemu-system-arm; do
  if ! command -v "$tool" >/dev/null; then
    echo "SKIPPED: $tool not found (scripts/deps test installs it)"
    exit 77
  fi
done
if ! qemu-system-arm -M help | grep -q '^mps2-an500'; then
  echo "SKIPPED: this qemu-system-arm has no mps2-an500 machine"
  exit 77
fi

# Configure (or add the recorded inputs to an existing configuration), build the images.
# A build dir configured before the toolchain had -fcallgraph-info=su is configured afresh.
if [[ -f "$bdir/CMakeCache.txt" ]] && ! grep -q '^CMAKE_CXX_FLAGS:.*-fcallgraph-info=su' "$bdir/CMakeCache.txt"; then
  rm -f "$bdir/CMakeCache.txt"
fi
if [[ ! -f "$bdir/build.ninja" || ! -f "$bdir/CMakeCache.txt" ]] ||
   ! grep -q "^LWRCTL_BOARD_INPUTS_DIR:PATH=$recorded\$" "$bdir/CMakeCache.txt"; then
  mkdir -p "$bdir"
  cmake -S "$src" -B "$bdir" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/cortex-m7.cmake" \
    -DCMAKE_BUILD_TYPE=Release -DLWRCTL_HOST=OFF -DLWRCTL_BOARD_INPUTS_DIR="$recorded" \
    >"$out/configure.log" 2>&1 || { cat "$out/configure.log"; echo "run-cortex-m7: configure failed"; exit 1; }
fi
cmake --build "$bdir" -j "$jobs" --target lwrctl_board_an500_case1 lwrctl_board_an500_case2 lwrctl_board_an500_case3

# The linked images: no allocator, no stdio, no exception runtime, no syscalls.
forbidden='^(malloc|calloc|realloc|free|_malloc_r|_free_r|_sbrk|_sbrk_r|_Znwj|_Znaj|_ZdlPv.*|_ZdaPv.*'
forbidden+='|__cxa_throw|__cxa_allocate_exception|__gxx_personality_v0|_Unwind_RaiseException'
forbidden+='|printf|puts|fwrite|fputs|_write|_write_r|_read|_open|_close|_fstat|_isatty|_kill|_getpid|abort|exit|_exit)$'
status=0
for c in 1 2 3; do
  elf=$(find "$bdir" -name "lwrctl_board_an500_case$c.elf" -print -quit)
  bad=$(arm-none-eabi-nm "$elf" | awk '{print $NF}' | grep -E "$forbidden" || true)
  if [[ -n "$bad" ]]; then
    echo "run-cortex-m7: $(basename "$elf") contains $(echo $bad)"
    status=1
  fi
done
[[ $status -eq 0 ]] || exit 1

names=(I II III)
for c in 1 2 3; do
  name=${names[$((c - 1))]}
  elf=$(find "$bdir" -name "lwrctl_board_an500_case$c.elf" -print -quit)
  "$host_replay" "$c" >"$out/host_case$c.txt"
  start=$(date +%s.%N)
  rc=0
  rm -f "$out/board_case$c.txt"
  timeout 600 qemu-system-arm -M mps2-an500 -nographic -monitor none -serial null \
    -chardev file,id=semihosting,path="$out/board_case$c.txt" \
    -semihosting-config enable=on,target=native,chardev=semihosting -icount shift=0 -kernel "$elf" \
    >"$out/board_case$c.err" 2>&1 || rc=$?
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
