#!/bin/sh
# The control cycle before and after, side by side in one run (issue 23): builds the
# baseline commit beside HEAD (a detached git worktree under BUILD_DIR/baseline, with HEAD's
# output-comparison tool lwrctl_step_outputs added to it), runs bench/step/callgrind.sh on
# both, and compares every output of step() on the same 1000 closed-loop states (written
# by the baseline, replayed by both builds).
#   bench/step/before_after.sh BUILD_DIR [BASELINE_COMMIT] [N]
# BASELINE_COMMIT defaults to 315ed95 (main before issue 23). Needs git, valgrind, and the
# baseline's build dependencies (the same as HEAD's).
set -eu
build=${1:?usage: before_after.sh BUILD_DIR [BASELINE_COMMIT] [N]}
base=${2:-315ed95}
n=${3:-1000}
root=$(cd "$(dirname "$0")/../.." && pwd)
build=$(cd "$build" && pwd)
src="$build/baseline/src"
bdir="$build/baseline/build"
if [ ! -e "$src/.git" ] || [ "$(git -C "$src" rev-parse HEAD)" != "$(git -C "$root" rev-parse "$base^{commit}")" ]; then
  rm -rf "$src"
  git -C "$root" worktree prune
  git -C "$root" worktree add --detach -f "$src" "$base" >/dev/null
fi
# HEAD's comparison tool, built against the baseline's firmware (it uses only the public
# Controller API of both).
cp "$root/bench/step/step_outputs.cpp" "$src/bench/step/step_outputs.cpp"
if ! grep -q lwrctl_step_outputs "$src/bench/step/CMakeLists.txt"; then
  printf '\nadd_executable(lwrctl_step_outputs step_outputs.cpp)\ntarget_link_libraries(lwrctl_step_outputs PRIVATE lwrctl_step_cases)\n' \
    >>"$src/bench/step/CMakeLists.txt"
fi
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S "$src" -B "$bdir" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$bdir" -j "$jobs" --target lwrctl_step_callgrind lwrctl_step_outputs >/dev/null
cmake --build "$build" -j "$jobs" --target lwrctl_step_callgrind lwrctl_step_outputs >/dev/null

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# Each driver is measured by its own commit's callgrind.sh: HEAD's script may ask a driver
# for rows (modes) it does not have (e.g. "estimator", added after 315ed95).
base_script="$src/bench/step/callgrind.sh"
[ -x "$base_script" ] || base_script="$root/bench/step/callgrind.sh"
"$base_script" "$bdir" "$n" >"$tmp/base.txt"
"$root/bench/step/callgrind.sh" "$build" "$n" >"$tmp/head.txt"
echo "step() instructions per cycle (callgrind mean over $n closed-loop states), baseline $(git -C "$root" rev-parse --short "$base") against HEAD $(git -C "$root" rev-parse --short HEAD), one run:"
printf '%-8s %-16s %10s %10s %8s\n' case row baseline HEAD ratio
for c in CaseI CaseII CaseIII; do
  for w in firmware collision collision-event sensing; do
    b=$(awk -v c=$c -v w=$w '$1 == c && $2 == w { print $3 }' "$tmp/base.txt")
    h=$(awk -v c=$c -v w=$w '$1 == c && $2 == w { print $3 }' "$tmp/head.txt")
    awk -v c=$c -v w=$w -v b="$b" -v h="$h" 'BEGIN { printf "%-8s %-16s %10d %10d %8.3f\n", c, w, b, h, h / b }'
  done
  awk -v c=$c '$1 == c && $2 == "coll/fw" { printf "%-8s %-16s %10s %10.2f  (HEAD, idle / event)\n", c, "coll/fw", "", $3 }' "$tmp/head.txt"
done
echo
echo "every output of step() on the same states, HEAD against the baseline (max_j |a_j - b_j| / max(1, max_j |b_j|) per output, over the cycles):"
for c in 1 2 3; do
  "$bdir/bench/step/lwrctl_step_outputs" states $c "$n" "$tmp/states$c.txt"
  "$bdir/bench/step/lwrctl_step_outputs" replay $c "$tmp/states$c.txt" "$tmp/base$c.txt"
  "$build/bench/step/lwrctl_step_outputs" replay $c "$tmp/states$c.txt" "$tmp/head$c.txt"
  echo " case $c:"
  "$build/bench/step/lwrctl_step_outputs" compare "$tmp/head$c.txt" "$tmp/base$c.txt"
done
