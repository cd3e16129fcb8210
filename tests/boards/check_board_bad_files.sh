#!/usr/bin/env bash
# boards.linux_program_bad_files_exit_3 (issue 20 item 2): a bad bus or controller file
# is exit 3 naming the file and the key, before anything is opened: the program gets no
# further than reading its files (no kernel check, no interface opened, no output).
#   check_board_bad_files.sh LWRCTL_BOARD SOURCE_DIR TMP_DIR
set -uo pipefail
board=$(realpath "$1") cfg=$2/firmware/boards/linux/config tmp=$3
mkdir -p "$tmp"
status=0
sed 's/"node_id": 6,/"node_id": 5,/' "$cfg/bus_two_fd.json" >"$tmp/bad_bus.json"
sed 's/"torque_scale": 0.5/"torque_scale": -1/' "$cfg/controller_case1.json" >"$tmp/bad_controller.json"
expect() {  # expect WHAT KEY ARGS...
  local what=$1 key=$2
  shift 2
  local err rc bad=0
  err=$(cd "$tmp" && "$board" "$@" --out "$tmp/should_not_exist" 2>&1 >/dev/null)
  rc=$?
  if [[ $rc -ne 3 ]]; then echo "$what: exit $rc, not 3: $err"; bad=1; fi
  if [[ "$err" != *"$key"* ]]; then echo "$what: the message does not name $key: $err"; bad=1; fi
  if [[ "$err" == *"cannot open"* || "$err" == *"PREEMPT_RT"* || -e "$tmp/should_not_exist" ]]; then
    echo "$what: got past reading its files: $err"; bad=1
  fi
  if [[ $bad -eq 0 ]]; then echo "ok, $what: $err"; else status=1; fi
}
expect "bad bus file" "bad_bus.json: key 'joints[5].node_id'" --bus "$tmp/bad_bus.json"
expect "bad controller file" "bad_controller.json: key 'safety.torque_scale'" \
  --bus "$cfg/bus_two_fd.json" --controller "$tmp/bad_controller.json"
expect "missing controller file" "nonexistent.json: cannot be read" --can can0,can1 --controller nonexistent.json
exit $status
