#!/bin/sh
# Instruction counts per call of the model's cycle set (callgrind is deterministic).
#   bench/model/callgrind.sh BUILD_DIR [STATES]
# Runs lwrctl_model_callgrind under valgrind --tool=callgrind with --toggle-collect on the
# measured function: one run per state (STATES runs, default 10) gives each state's exact
# count, one run of 1000 calls on 1000 states gives the mean. LD_BIND_NOW=1 keeps the
# dynamic linker's lazy binding of sin/cos out of the first call.
set -eu
build=${1:?usage: callgrind.sh BUILD_DIR [STATES]}
states=${2:-10}
mean_calls=1000
bin="$build/bench/model/lwrctl_model_callgrind"
[ -x "$bin" ] || { echo "callgrind.sh: $bin not built (cmake --build $build --target lwrctl_model_callgrind)" >&2; exit 1; }
command -v valgrind >/dev/null || { echo "callgrind.sh: valgrind not installed (apt-get install valgrind)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# Ir collected inside FUNCTION over N calls on the states of SEED.
count() {  # FUNCTION N SEED
  LD_BIND_NOW=1 valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" --toggle-collect="$1" \
    "$bin" "$2" "$3" >/dev/null 2>"$tmp/log" || { cat "$tmp/log" >&2; exit 1; }
  sed -n 's/^summary: *\([0-9]*\).*/\1/p; s/^totals: *\([0-9]*\).*/\1/p' "$tmp/cg.out" | head -n 1
}

echo "callgrind instruction counts per call ($(valgrind --version), $bin)"
printf '%-34s %10s %10s %10s %10s %12s\n' function min max mean spread "mean(1000)"
for fn in lwrctl_model_cycle_set lwrctl_model_cycle_generated lwrctl_kdl_cycle_set; do
  list=""
  s=1
  while [ "$s" -le "$states" ]; do
    list="$list $(count "$fn" 1 "$s")"
    s=$((s + 1))
  done
  total=$(count "$fn" "$mean_calls" 12345)
  echo "$list" | awk -v fn="$fn" -v total="$total" -v calls="$mean_calls" '{
    min = $1; max = $1; sum = 0
    for (i = 1; i <= NF; ++i) { if ($i < min) min = $i; if ($i > max) max = $i; sum += $i }
    printf "%-34s %10d %10d %10.0f %10d %12.1f\n", fn, min, max, sum / NF, max - min, total / calls
  }'
done
echo "(cycle_set: sincos + FK + M + C + g + velocity terms, J of tool tip and wrist, Jdot qd of both;"
echo " cycle_generated: the same without the 7 sin/cos calls; kdl_cycle_set: the same set from"
echo " Orocos KDL, C matrix by 14 Coriolis-vector calls; spread = max - min over $states states)"
