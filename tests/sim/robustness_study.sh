#!/usr/bin/env bash
# The robustness study of issue 18 (docs/results.md, "Robustness") on a seed no one can
# tune: derived from the commit under test (the first 12 hex digits of HEAD), printed.
# Passes when every run inside the design region held (ended ok with no fallback, safe
# hold, velocity-limit, inconsistent-sensor or input-guard event) and the worst task's
# error over the pushes' constant parts stayed within 2x its nominal twin at the median
# and 5x at p95.
#   robustness_study.sh LWRCTL_SIM SOURCE_DIR OUT_DIR [COUNT]
set -euo pipefail
sim=$1 src=$2 out=$3 count=${4:-12}
if sha=$(git -C "$src" rev-parse HEAD 2>/dev/null); then
  seed=$((16#${sha:0:12}))
  from="commit ${sha:0:12}"
else
  seed=$(date +%s)
  from="the clock (no git checkout)"
fi
echo "robustness study: seed $seed (from $from), $count runs"
rm -rf "$out"
"$sim" robustness --count "$count" --seed "$seed" --jobs 2 --out "$out" --worst 3
/usr/bin/python3 - "$out/robustness.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
a = r["all"]
bad = [x for x in r["runs"] if x["inside_design_region"] and not x["held"]]
for x in bad:
    print(f"NOT HELD: run {x['index']} {x['case']} observer={x['observer']}: {x['status']}, events {x['events']}")
ok = True
if bad:
    ok = False
med, p95 = a["error_ratio_median"], a["error_ratio_p95"]
print(f"inside {a['inside']} of {a['runs']}, held {a['held']}; error ratio median {med}, p95 {p95}")
if a["inside"] > 0 and (med is None or med > 2.0 or p95 is None or p95 > 5.0):
    print("error ratio beyond 2x (median) / 5x (p95) of the nominal twins")
    ok = False
sys.exit(0 if ok else 1)
PY
