#!/bin/sh
# Instructions per control cycle (callgrind is deterministic): the firmware step() and the
# reference implementation of each paper case, on the 1000 closed-loop states of
# lwrctl_bench_step. The driver switches collection on only around each step() call and
# dumps after it (--combine-dumps=yes: one part per cycle in one file), so every part is
# exactly one cycle; the table gives mean, min and max over the N cycles. Rows "collision"
# and "collision-event": the firmware with the collision pipeline on, idle and with an
# event (and the isolation fit) in every cycle (step_callgrind.cpp); "coll/fw": their
# means over the firmware's. Row "sensing": the firmware with the plausibility check of q
# and qd on (sensing.hpp, issue 18); "sens/fw" its mean over the firmware's. Row
# "estimator": the same with the velocity estimator on; "est/fw" its mean over the firmware's.
#   bench/step/callgrind.sh BUILD_DIR [N]        (N = number of states, default 1000)
# LD_BIND_NOW=1 keeps the dynamic linker's lazy binding out of the first cycle. The driver
# is built with -mno-avx512f (valgrind 3.19 stops with SIGILL on AVX-512); do not use a
# build dir configured with -march=native for the libraries it links.
set -eu
build=${1:?usage: callgrind.sh BUILD_DIR [N]}
n=${2:-1000}
bin="$build/bench/step/lwrctl_step_callgrind"
[ -x "$bin" ] || { echo "callgrind.sh: $bin not built (cmake --build $build --target lwrctl_step_callgrind)" >&2; exit 1; }
command -v valgrind >/dev/null || { echo "callgrind.sh: valgrind not installed (apt-get install valgrind)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# Ir of every dumped part (one per cycle) of one run: WHICH CASE.
parts() {
  LD_BIND_NOW=1 valgrind --tool=callgrind --collect-atstart=no --combine-dumps=yes \
    --callgrind-out-file="$tmp/cg.out" "$bin" "$1" "$2" "$n" >"$tmp/stdout" 2>"$tmp/log" ||
    { cat "$tmp/log" >&2; exit 1; }
  # One part per CALLGRIND_DUMP_STATS ("Trigger: Client Request"); the final part written at
  # program termination holds nothing collected and is skipped.
  awk '/^desc: Trigger:/ { client = ($0 ~ /Client Request/) }
       /^summary:/ { if (client) print $2 }' "$tmp/cg.out"
}

echo "callgrind instructions per control cycle ($(valgrind --version), $n closed-loop states, $bin)"
printf '%-8s %-10s %12s %12s %12s\n' case impl mean min max
for c in 1 2 3; do
  case $c in 1) name=CaseI ;; 2) name=CaseII ;; 3) name=CaseIII ;; esac
  for which in firmware reference collision collision-event sensing estimator; do
    parts "$which" "$c" > "$tmp/$which.$c"
    awk -v c="$name" -v w="$which" -v n="$n" '
      { v = $1 + 0; if (NR == 1 || v < min) min = v; if (NR == 1 || v > max) max = v; sum += v }
      END {
        if (NR != n) { printf "callgrind.sh: %d parts for %d cycles\n", NR, n > "/dev/stderr"; exit 1 }
        printf "%-8s %-10s %12.0f %12d %12d\n", c, w, sum / NR, min, max
      }' "$tmp/$which.$c"
  done
  awk -v c="$name" 'FNR == 1 { f++ } { s[f] += $1; n[f]++ } END {
    printf "%-8s %-10s %12.1f\n", c, "ratio", (s[2] / n[2]) / (s[1] / n[1])
    printf "%-8s %-10s %12.2f %12.2f\n", c, "coll/fw", (s[3] / n[3]) / (s[1] / n[1]), (s[4] / n[4]) / (s[1] / n[1])
    printf "%-8s %-10s %12.3f\n", c, "sens/fw", (s[5] / n[5]) / (s[1] / n[1])
    printf "%-8s %-10s %12.3f\n", c, "est/fw", (s[6] / n[6]) / (s[1] / n[1]) }' \
    "$tmp/firmware.$c" "$tmp/reference.$c" "$tmp/collision.$c" "$tmp/collision-event.$c" "$tmp/sensing.$c" \
    "$tmp/estimator.$c"
done
