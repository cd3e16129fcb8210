#!/usr/bin/env bash
# The collision study of issue 19 (docs/collisions.md, "The study over seeds") on a seed no
# one can tune: derived from the commit under test (commit_seed.sh), printed. Asserts what
# the design guarantees on any seed, not figures of one seed:
#   - no collision-class cycle in Cases I-III with their pushes (nominal masses, +-10 %,
#     friction, both), with exact sensors and with the sensor noise of --sensor-noise
#     (the levels raised by that noise, collision.hpp detection_noise);
#   - with exact sensors, no alarm before an impact's first contact that no true crossing
#     of the levels explains (with the noise, reported: a link striking the platform in
#     the study's fast motion can leave a few cycles);
#   - every impact whose true torque as r can see it (less an impactor's force on the tool
#     along a force task's axes, which eq. 1 takes for the intentional contact), through
#     the detection's filters, exceeds 1.5 x the levels' model part plus 2 x their noise
#     part (the noise can take away what the level adds) is detected within 5 ms of that
#     (exact sensors: 1.5 x the levels; and with the noise; an impact
#     that throws the controller into the safe hold within those 5 ms is left out: the
#     input guard, not the pipeline, answers it);
#   - the same two with exact sensors and the velocity-window test on with its model term
#     derived from the stated uncertainty (--velocity-window 5 --derived-window-levels:
#     collision.hpp velocity_window_model(), a bound; the tuned term alarms there);
#   - with the noise, no impact detected within 5 ms of reaching 20 N whose clairvoyant
#     bound (detection_bound.hpp) gives it a chance below 0.2 % (SNR < z - 2.9): the bound
#     holds for any detector, the pipeline's too (its false alarms are as rare), so a
#     pipeline beating it means the bound is wrong;
# The issue's done-when figures (99 % within 5 ms, 90 % right link, ...) are printed
# per seed, not asserted: docs/collisions.md reports which are not met.
#   collision_study.sh LWRCTL_SIM SOURCE_DIR OUT_DIR [COUNT]
set -euo pipefail
sim=$1 src=$2 out=$3 count=${4:-24}
# shellcheck source=commit_seed.sh
. "$(dirname "$0")/commit_seed.sh"
commit_seed "$src"
echo "collision study: seed $seed (from $from), $count impacts, exact sensors, --sensor-noise, and the derived velocity window"
rm -rf "$out"
"$sim" collisions --count "$count" --pushes 6 --seed "$seed" --tuning-seeds none --jobs 2 \
  --out "$out/exact" > /dev/null
"$sim" collisions --count "$count" --pushes 0 --seed "$seed" --tuning-seeds none --jobs 2 \
  --sensor-noise --out "$out/noise" > /dev/null
"$sim" collisions --count "$count" --pushes 6 --seed "$seed" --tuning-seeds none --jobs 2 \
  --velocity-window 5 --derived-window-levels --out "$out/window" > /dev/null
/usr/bin/python3 - "$out/exact/study.json" "$out/noise/study.json" "$out/window/study.json" <<'PY'
import json, sys
ok = True
for path, name in ((sys.argv[1], "exact sensors"), (sys.argv[2], "sensor noise"),
                   (sys.argv[3], "exact sensors, derived velocity window")):
    s = json.load(open(path))["per_seed"][0]
    f = s["figures"]
    g = lambda k: "n/a" if f.get(k) is None else f"{f[k]:.3g}"
    print(f"{name}: seed {s['seed']}: impacts reaching 20 N {g('reach20')}, within 5 ms of "
          f"reaching it {g('reach20f_5ms')} % (links 2-7 {g('reach20f_5ms_links2_7')} %; of the "
          f"contact {g('reach20_5ms')} %), max delay {g('reach20f_delay_max')} ms; right link "
          f"{g('right_link')} %, or the alternative {g('right_or_alt')} %; force error "
          f"(links 4-7) {g('force_error_4_7')}, point {g('point_error_4_7')} mm; pushing "
          f"bodies detected {g('pushes_detected')} %; runs in the safe hold before a contact "
          f"{g('safe_hold')}, after {g('safe_hold_after')}")
    def check(cond, what):
        global ok
        if not cond:
            print(f"FAILED ({name}): {what}")
            ok = False
    check(f["fa_pushes_collision"] == 0,
          f"{f['fa_pushes_collision']} collision-class cycles in Cases I-III with their pushes")
    if name.startswith("exact sensors"):
        check(f["alarm_before_contact_false"] == 0,
              f"{f['alarm_before_contact_false']} runs with an unexplained alarm before the contact")
    else:  # with noise: a link striking the platform in fast motion can leave a few (reported)
        print(f"{name}: {f['alarm_before_contact_false']} impact runs with an alarm before the "
              "contact that no true crossing of the levels within 50 ms explains")
    if name.startswith("exact sensors"):
        check(f["seen"] > 0, "no impact exceeded 1.5 x the levels: the study tests nothing")
    else:
        print(f"{name}: {f['seen']} impacts exceeded 1.5 x the (raised) levels")
    if name == "sensor noise":
        print(f"{name}: the clairvoyant bound allows {g('bound_allows_5ms')} % of the impacts "
              f"reaching 20 N within 5 ms (links 2-7 {g('bound_allows_5ms_links2_7')} %), the "
              f"pipeline detects {g('bound_allowed_detected_5ms')} % of those")
        runs = json.load(open(path))["impacts"]
        for im in runs:
            b, r = im.get("no_reaction", {}), im.get("reflex", {})
            if im.get("kind") == "push" or b.get("t20") is None or b["t20"] < 0:
                continue
            check(b.get("snr_bound_5ms") is not None, f"impact {im['index']}: no bound")
            if r["detected"] and b.get("snr_bound_5ms") is not None:
                d20 = r["delay_ms"] + 1e3 * (r["first_contact"] - b["t20"])
                check(d20 > 5.0 + 1e-6 or b["snr_bound_5ms"] >= b["bound_z"] - 2.9,
                      f"impact {im['index']} detected {d20:.2f} ms after 20 N with the bound's "
                      f"SNR {b['snr_bound_5ms']:.2f} (z {b['bound_z']:.2f})")
    check(f["seen"] == 0 or f["seen_5ms"] == 100.0,
          f"of the impacts exceeding 1.5 x the levels only {f['seen_5ms']} % detected within 5 ms")
sys.exit(0 if ok else 1)
PY
