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

for tool in arm-none-eabi-g++ arm-none-eabi-nm arm-none-eabi-objdump qemu-system-arm; do
  if ! command -v "$tool" >/dev/null; then
    echo "SKIPPED: $tool not found (scripts/deps test installs it)"
    exit 77
  fi
done
if ! qemu-system-arm -M help | grep -q '^mps2-an500'; then
  echo "SKIPPED: this qemu-system-arm has no mps2-an500 machine"
  exit 77
fi
[[ -f "$recorded/recorded_collision.hpp" ]] || { echo "run-cortex-m7-collision: no $recorded/recorded_collision.hpp"; exit 1; }

# Configure as run-cortex-m7.sh does (the same build dir and cache checks).
if [[ -f "$bdir/CMakeCache.txt" ]] && ! grep -q '^CMAKE_CXX_FLAGS:.*-fcallgraph-info=su' "$bdir/CMakeCache.txt"; then
  rm -f "$bdir/CMakeCache.txt"
fi
if [[ ! -f "$bdir/build.ninja" || ! -f "$bdir/CMakeCache.txt" ]] ||
   ! grep -q "^LWRCTL_BOARD_INPUTS_DIR:PATH=$recorded\$" "$bdir/CMakeCache.txt"; then
  mkdir -p "$bdir"
  cmake -S "$src" -B "$bdir" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/cortex-m7.cmake" \
    -DCMAKE_BUILD_TYPE=Release -DLWRCTL_HOST=OFF -DLWRCTL_BOARD_INPUTS_DIR="$recorded" \
    >"$out/configure.log" 2>&1 || { cat "$out/configure.log"; echo "run-cortex-m7-collision: configure failed"; exit 1; }
fi
cmake --build "$bdir" -j "$jobs" --target lwrctl_board_an500_collision
elf=$(find "$bdir" -name "lwrctl_board_an500_collision.elf" -print -quit)

forbidden='^(malloc|calloc|realloc|free|_malloc_r|_free_r|_sbrk|_sbrk_r|_Znwj|_Znaj|_ZdlPv.*|_ZdaPv.*'
forbidden+='|__cxa_throw|__cxa_allocate_exception|__gxx_personality_v0|_Unwind_RaiseException'
forbidden+='|printf|puts|fwrite|fputs|_write|_write_r|_read|_open|_close|_fstat|_isatty|_kill|_getpid|abort|exit|_exit)$'
bad=$(arm-none-eabi-nm "$elf" | awk '{print $NF}' | grep -E "$forbidden" || true)
if [[ -n "$bad" ]]; then
  echo "run-cortex-m7-collision: $(basename "$elf") contains $(echo $bad)"
  exit 1
fi

"$host_replay" 4 >"$out/host_collision.txt"
rm -f "$out/board_collision.txt"
rc=0
timeout 600 qemu-system-arm -M mps2-an500 -nographic -monitor none -serial null \
  -chardev file,id=semihosting,path="$out/board_collision.txt" \
  -semihosting-config enable=on,target=native,chardev=semihosting -icount shift=0 -kernel "$elf" \
  >"$out/board_collision.err" 2>&1 || rc=$?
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
