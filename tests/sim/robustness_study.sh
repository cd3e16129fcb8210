#!/usr/bin/env bash
# The robustness study of issue 18 (docs/results.md, "Robustness") on a seed no one can
# tune: derived from the commit under test (the first 12 hex digits of HEAD), printed.
# Passes when every run inside the design region held (ended ok with no fallback, safe
# hold, velocity-limit, inconsistent-sensor or input-guard event); prints the error ratios.
#   robustness_study.sh LWRCTL_SIM SOURCE_DIR OUT_DIR [COUNT]
set -euo pipefail
sim=$1 src=$2 out=$3 count=${4:-12}
# shellcheck source=commit_seed.sh
. "$(dirname "$0")/commit_seed.sh"
commit_seed "$src"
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
# The error ratio against the noiseless twins is reported, not asserted: the plant's model
# error (uncompensated without the observer; friction and masses through the observer's
# bandwidth with it) and the encoder noise inside the tasks' band keep it above issue 18's
# 2x / 5x goal (docs/results.md, "Robustness", lists it as not reached, with the split
# into sensing and plant ratios against the plant twin).
if a["inside"] < a["runs"] // 2:
    print("fewer than half the runs inside the design region: the study does not test much")
    ok = False
sys.exit(0 if ok else 1)
PY
