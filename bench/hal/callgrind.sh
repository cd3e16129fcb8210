#!/bin/sh
# Instructions per control cycle of the HAL's parts (callgrind is deterministic): the
# JointDrives facade's read() and write(), Controller<CaseIII>::step() inside the cycle,
# the whole cycle (read + step + write) and step() alone, on the 1000 replayed cycles of
# lwrctl_bench_hal. One valgrind run per part; the driver switches collection on only
# around that part and dumps after each cycle (--combine-dumps=yes: one part per cycle
# in one file), so every part is exactly one cycle; the table gives mean, min and max
# over the N cycles, then the ratios of the means.
#   bench/hal/callgrind.sh BUILD_DIR [N [CASE]]  (N = number of cycles, default 1000;
#                                                CASE = I, II or III, default III)
# LD_BIND_NOW=1 keeps the dynamic linker's lazy binding out of the first cycle. The driver
# is built with -mno-avx512f (valgrind 3.19 stops with SIGILL on AVX-512); do not use a
# build dir configured with -march=native for the libraries it links.
set -eu
build=${1:?usage: callgrind.sh BUILD_DIR [N]}
n=${2:-1000}
stack=${3:-III}
bin="$build/bench/hal/lwrctl_hal_callgrind"
[ -x "$bin" ] || { echo "callgrind.sh: $bin not built (cmake --build $build --target lwrctl_hal_callgrind)" >&2; exit 1; }
command -v valgrind >/dev/null || { echo "callgrind.sh: valgrind not installed (apt-get install valgrind)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# Ir of every dumped part (one per cycle) of one run: PART.
parts() {
  LD_BIND_NOW=1 valgrind --tool=callgrind --collect-atstart=no --combine-dumps=yes \
    --callgrind-out-file="$tmp/cg.out" "$bin" "$1" "$n" "$stack" >"$tmp/stdout" 2>"$tmp/log" ||
    { cat "$tmp/log" >&2; exit 1; }
  # One part per CALLGRIND_DUMP_STATS ("Trigger: Client Request"); the final part written at
  # program termination holds nothing collected and is skipped.
  awk '/^desc: Trigger:/ { client = ($0 ~ /Client Request/) }
       /^summary:/ { if (client) print $2 }' "$tmp/cg.out"
}

echo "callgrind instructions per control cycle, Case $stack ($(valgrind --version), $n replayed cycles, $bin)"
printf '%-8s %12s %12s %12s\n' part mean min max
for p in read write step cycle alone; do
  parts "$p" > "$tmp/$p"
  awk -v p="$p" -v n="$n" '
    { v = $1 + 0; if (NR == 1 || v < min) min = v; if (NR == 1 || v > max) max = v; sum += v }
    END {
      if (NR != n) { printf "callgrind.sh: %d parts for %d cycles\n", NR, n > "/dev/stderr"; exit 1 }
      printf "%-8s %12.0f %12d %12d\n", p, sum / NR, min, max
    }' "$tmp/$p"
done
mean() { awk '{ s += $1 } END { printf "%.6f", s / NR }' "$tmp/$1"; }
awk -v r="$(mean read)" -v w="$(mean write)" -v s="$(mean step)" -v c="$(mean cycle)" -v a="$(mean alone)" 'BEGIN {
  printf "ratios of the means: cycle / step alone %.3f, cycle / step in cycle %.3f, (read + write) / step alone %.3f\n",
    c / a, c / s, (r + w) / a }'
