#!/usr/bin/env bash
# The checks of vcan.board_bitrates_on_vcan (bitrates.sh) on the VM's outputs in OUT_DIR.
#   check_bitrates.sh OUT_DIR
set -uo pipefail
out=$1
fail=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }
rc_of() { sed -n "s/^$1 rc=//p" "$out/rc.txt" 2>/dev/null | tail -n 1; }
for run in check set; do
  word=checked
  [[ $run == set ]] && word=set
  f=$out/$run.board.txt
  for dev in can0 can1; do
    line="lwrctl-board: $dev is a virtual CAN interface (vcan): it has no bit timing; bit rates not $word on it"
    if [[ $(grep -cxF -- "$line" "$f" 2>/dev/null) == 1 ]]; then ok "$run: '$line'"; else bad "$run: no line '$line' in $f"; fi
  done
  # The run went on: the communication test's verdict, exit 0. (Zero torque: the simulated
  # arm sags out of its limits, so the plant's exit is not checked, as in vcan.two_process.)
  v=$(grep -m1 "verdict:" "$f" 2>/dev/null)
  [[ -n "$v" ]] && ok "$run: $v" || bad "$run: no verdict printed (the run did not go on)"
  [[ $(rc_of "$run board") == 0 ]] && ok "$run: lwrctl-board exit 0" || bad "$run: lwrctl-board exit $(rc_of "$run board")"
  # The summary records both interfaces as read: kind vcan, nothing set.
  s=$out/$run/board/ctrl_summary.json
  if python3 - "$s" <<'PY'; then ok "$run: ctrl_summary.json bitrates: vcan, vcan, nothing set"; else bad "$run: ctrl_summary.json bitrates"; fi
import json, sys
b = json.load(open(sys.argv[1]))["bitrates"]
assert [x["interface"] for x in b] == ["can0", "can1"], b
assert all(x["interface_read"]["kind"] == "vcan" and x["set"] is False for x in b), b
assert all(x["file"] == {"bitrate": 1000000, "data_bitrate": 5000000, "fd": True} for x in b), b
PY
done
# Not a CAN interface: exit 7 naming it, nothing opened.
f=$out/notcan.board.txt
grep -qF "lwrctl-board: lo is not a CAN interface (kind 'none'); nothing was sent" "$f" 2>/dev/null &&
  ok "notcan: $(grep -m1 'not a CAN' "$f")" || bad "notcan: no 'lo is not a CAN interface' line in $f"
[[ $(rc_of "notcan board") == 7 ]] && ok "notcan: exit 7" || bad "notcan: exit $(rc_of "notcan board"), expected 7"
grep -q "cannot open" "$f" 2>/dev/null && bad "notcan: got as far as opening a bus"
[[ -e $out/notcan ]] && bad "notcan: an output was written"
exit $fail
