#!/usr/bin/env bash
# The aarch64 Linux board test (issue 11): cross-builds model, firmware, hal (with the
# SocketCAN port), the board program lwrctl-board (issue 20; its link check runs in the
# cross ctest), their unit tests and the fixed-input run with the aarch64-linux toolchain
# (LWRCTL_CROSS_TESTS=ON, as the preset aarch64-linux) into its own build dir, runs the
# unit tests under qemu-user (ctest, CMAKE_CROSSCOMPILING_EMULATOR) and compares the
# fixed-input run with the host's (compare_runs.py, bit for bit; docs/boards.md).
#   run-aarch64.sh CROSS_BUILD_DIR RECORDED_DIR HOST_REPLAY OUT_DIR
# Exit 77 (ctest: skipped) with the reason where a tool is missing. Incremental.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
bdir=$1 recorded=$2 host_replay=$3 out=$4
jobs=${LWRCTL_CROSS_JOBS:-2}
mkdir -p "$out"

for tool in aarch64-linux-gnu-g++; do
  command -v "$tool" >/dev/null || { echo "SKIPPED: $tool not found (scripts/deps test installs g++-aarch64-linux-gnu)"; exit 77; }
done
qemu=$(command -v qemu-aarch64-static || command -v qemu-aarch64 || true)
[[ -n "$qemu" ]] || { echo "SKIPPED: neither qemu-aarch64-static nor qemu-aarch64 found (scripts/deps test installs qemu-user-static)"; exit 77; }
[[ -f /usr/src/googletest/CMakeLists.txt ]] || { echo "SKIPPED: no GoogleTest source in /usr/src/googletest (libgtest-dev)"; exit 77; }
[[ -d /usr/aarch64-linux-gnu/lib ]] || { echo "SKIPPED: no aarch64 sysroot in /usr/aarch64-linux-gnu (libc6-dev-arm64-cross)"; exit 77; }

# vcan.board_aarch64_matches_x86 builds its lwrctl-board in the same directory: one at a time.
mkdir -p "$bdir"
exec {lock}>"$bdir.lock"
flock "$lock"
# Configured afresh when the inputs moved or the cached C++ flags predate the toolchain's
# unfused-NEON header (flags come from the toolchain only at the first configure).
if [[ ! -f "$bdir/build.ninja" || ! -f "$bdir/CMakeCache.txt" ]] ||
   ! grep -q "^LWRCTL_BOARD_INPUTS_DIR:PATH=$recorded\$" "$bdir/CMakeCache.txt" ||
   ! grep -q "^CMAKE_CXX_FLAGS:.*aarch64-unfused-neon.h" "$bdir/CMakeCache.txt"; then
  rm -f "$bdir/CMakeCache.txt"
  cmake -S "$src" -B "$bdir" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/aarch64-linux-gnu.cmake" \
    -DCMAKE_BUILD_TYPE=Release -DLWRCTL_HOST=OFF -DLWRCTL_CROSS_TESTS=ON -DLWRCTL_BOARD_INPUTS_DIR="$recorded" \
    >"$out/configure.log" 2>&1 || { cat "$out/configure.log"; echo "run-aarch64: configure failed"; exit 1; }
fi
cmake --build "$bdir" -j "$jobs"
flock -u "$lock"
aarch64-linux-gnu-readelf -h "$bdir/tests/boards/cross/lwrctl_board_replay" 2>/dev/null | grep -q 'AArch64' ||
  { echo "run-aarch64: the replay program is not an aarch64 executable"; exit 1; }
aarch64-linux-gnu-readelf -h "$bdir/firmware/boards/linux/lwrctl-board" 2>/dev/null | grep -q 'AArch64' ||
  { echo "run-aarch64: the board program lwrctl-board is not an aarch64 executable"; exit 1; }

status=0
# The unit tests under qemu-user. Left out: the Cortex-M7 symbol check and the Python
# stability check that tests/firmware also declares (host tools, run by the host suite).
(cd "$bdir" && ctest -j "$jobs" --output-on-failure -E 'cortex_m7|stability_region' >"$out/ctest.log" 2>&1) || status=1
grep -E '^[0-9]+% tests passed|tests failed|Total Test time' "$out/ctest.log" || true
[[ $status -eq 0 ]] || { grep -E 'Failed|\*\*\*' "$out/ctest.log" | head -20; }
n=$(grep -oE 'out of [0-9]+' "$out/ctest.log" | tail -1 | awk '{print $3}')
[[ -n "$n" && "$n" -gt 0 ]] || { echo "run-aarch64: no unit tests ran"; status=1; }

# The fixed-input run under qemu-user against the host's.
names=(I II III)
"$qemu" -L /usr/aarch64-linux-gnu "$bdir/tests/boards/cross/lwrctl_board_replay" >"$out/board.txt" || status=1
"$host_replay" >"$out/host.txt"
for c in 1 2 3; do
  # --tol 0: bit for bit. The aarch64 build computes the host's IEEE operations
  # (-ffp-contract=off, cmake/toolchains/aarch64-unfused-neon.h; docs/boards.md).
  /usr/bin/python3 "$src/tests/boards/compare_runs.py" --host "$out/host.txt" --board "$out/board.txt" \
    --case "${names[$((c - 1))]}" --tol 0 --json "$out/case$c.json" || status=1
done
exit $status
