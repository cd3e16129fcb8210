#!/usr/bin/env bash
# ctest boards.ctrl_and_plant_bad_bus_file_exit_3: lwrctl-ctrl and `lwrctl-sim plant` read
# the bus file (--bus) before they open anything: a bad one is exit 3 naming the file
# and the key, nothing opened (on this host, without CAN, opening an interface is exit
# 7: a program that ignored the file would get that far). A good file with the option
# a file replaces refused (exit 2).
#   check_bad_bus_file.sh LWRCTL_CTRL LWRCTL_SIM SOURCE_DIR OUT_DIR
set -uo pipefail
ctrl=$1 sim=$2 src=$3 out=$4
rm -rf "$out" && mkdir -p "$out"
fail=0
python3 - "$src/firmware/boards/linux/config/bus_two_fd.json" "$out/bad.json" <<'PY'
import json, sys
b = json.load(open(sys.argv[1]))
b["joints"][3]["node_id"] = 2  # node 2 twice
json.dump(b, open(sys.argv[2], "w"))
PY
# A bus file naming an EDS with an unknown data type in [6040] (the plant builds joint
# 3's dictionary from it): exit 3 naming the EDS file, the section and the line.
eds_line=$(python3 - "$src/firmware/boards/linux/config" "$out" <<'PY'
import json, sys
src, out = sys.argv[1], sys.argv[2]
b = json.load(open(src + "/bus_two_fd.json"))
b["joints"][2]["eds"] = "bad_drive.eds"
json.dump(b, open(out + "/bad_eds.json", "w"))
lines = open(src + "/lwrctl_drive.eds").read().split("\n")
h = lines.index("[6040]")
k = next(i for i in range(h, len(lines)) if lines[i].startswith("DataType="))
lines[k] = "DataType=0x0099"
open(out + "/bad_drive.eds", "w").write("\n".join(lines))
print(k + 1)
PY
)
# A bus file naming a well-formed EDS without 0x6077 (torque actual), which the emulated
# drive's behaviour uses: refused by the node (exit 3 naming the EDS and the object), also
# before an interface opens.
python3 - "$src/firmware/boards/linux/config" "$out" <<'PY'
import json, re, sys
src, out = sys.argv[1], sys.argv[2]
b = json.load(open(src + "/bus_two_fd.json"))
b["joints"][5]["eds"] = "no_6077.eds"
json.dump(b, open(out + "/no_6077.json", "w"))
text = open(src + "/lwrctl_drive.eds").read()
# Drop the [6077] section(s) and the object list's entry (renumbered, count decreased).
sections = re.split(r"(?m)^(?=\[)", text)
kept = [x for x in sections if not re.match(r"\[6077(sub[0-9A-Fa-f]+)?\]", x)]
fixed = []
for sec in kept:
    if re.search(r"(?m)^[0-9]+=0x6077\s*$", sec):
        lines = sec.split("\n")
        entries = [l for l in lines if re.match(r"[0-9]+=0x", l) and not re.match(r"[0-9]+=0x6077\s*$", l)]
        head = [l for l in lines if not re.match(r"[0-9]+=0x", l)]
        head = [("SupportedObjects=%d" % len(entries)) if l.startswith("SupportedObjects=") else l for l in head if l.strip()]
        body = ["%d=%s" % (i + 1, l.split("=", 1)[1]) for i, l in enumerate(entries)]
        sec = "\n".join(head + body) + "\n\n"
    fixed.append(sec)
open(out + "/no_6077.eds", "w").write("".join(fixed))
PY
expect() {  # what rc pattern command...
  local what=$1 rc=$2 pat=$3; shift 3
  "$@" >"$out/o.txt" 2>&1
  local got=$?
  if [[ $got != "$rc" ]] || ! grep -q -- "$pat" "$out/o.txt"; then
    echo "FAIL: $what: exit $got (expected $rc), output:"; cat "$out/o.txt"; fail=1
  else
    echo "ok: $what: exit $got, $(grep -m1 -- "$pat" "$out/o.txt")"
  fi
}
key="bad.json: key 'joints\[3\].node_id': node-ID 2 twice"
expect "lwrctl-ctrl --bus bad" 3 "$key" "$ctrl" case1 --bus "$out/bad.json" --out "$out/ctrl"
expect "lwrctl-sim plant --bus bad" 3 "$key" "$sim" plant case1 --bus "$out/bad.json" --out "$out/plant" --no-plots
expect "lwrctl-sim plant --bus naming a bad EDS" 3 "bad_drive.eds:$eds_line: \[6040\]: DataType = '0x0099': unknown data type" \
  "$sim" plant case1 --bus "$out/bad_eds.json" --out "$out/plant" --no-plots
expect "lwrctl-sim plant --bus naming an EDS without 0x6077" 3 "no_6077.eds: .*0x6077" \
  "$sim" plant case1 --bus "$out/no_6077.json" --out "$out/plant" --no-plots
expect "lwrctl-ctrl --bus missing" 3 "nope.json: cannot be read" "$ctrl" case1 --bus "$out/nope.json" --out "$out/ctrl"
expect "lwrctl-ctrl --bus-layout beside the file" 2 "the bus file .* says this" "$ctrl" case1 --bus-layout one-fd
expect "lwrctl-ctrl --can count" 2 "has 2 bus(es), got 1 interface" "$ctrl" case1 --can vcan0
[[ ! -e "$out/ctrl" && ! -e "$out/plant" ]] || { echo "FAIL: an output was written"; fail=1; }
exit $fail
