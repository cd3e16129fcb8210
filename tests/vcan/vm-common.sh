# Sourced by the vcan tests that run programs in the VM (two-process.sh, bus-file.sh,
# board-aarch64.sh, bitrates.sh), after `here` (their folder) is set: the host side's
# directories, the guest script's first lines and the VM run.

# vm_setup BUILD_DIR OUT_DIR: sets src, build (absolute), out (emptied, absolute) and py.
vm_setup() {
  src=$(cd "$here/../.." && pwd)
  build=$(cd "$1" && pwd)
  out=$2
  rm -rf "$out"
  mkdir -p "$out"
  out=$(cd "$out" && pwd)
  py=/usr/bin/python3
  [[ -x $py ]] || py=python3
}

# vm_guest_header [IFACE...] > "$out/guest.sh": the guest script's start (in $out, with
# wait_for PATTERN FILE: up to 30 s for a line in a program's output) and, when given, the
# interfaces as CAN FD vcan buses (exit 121 in the guest when one cannot be made).
vm_guest_header() {
  cat <<HEAD
#!/bin/bash
set -u
cd "$out"
wait_for() { for i in \$(seq 300); do grep -q "\$1" "\$2" 2>/dev/null && return 0; sleep 0.1; done; return 1; }
HEAD
  local dev
  for dev in "$@"; do
    echo "ip link add dev $dev type vcan && ip link set $dev mtu 72 && ip link set $dev up || exit 121"
  done
}

# vm_run TIMEOUT_S: boots the VM with "$out/guest.sh" (run-in-vm.sh); exit 77 (skipped)
# where the VM cannot run here, exit 1 when the run failed; returns when it ran.
vm_run() {
  chmod +x "$out/guest.sh"
  local rc=0
  "$here/run-in-vm.sh" --image "$build/vcan-vm" --out "$out" --timeout "$1" -- "$out/guest.sh" || rc=$?
  [[ $rc -eq 77 ]] && exit 77
  [[ $rc -eq 0 ]] || { echo "FAIL: the VM run failed (rc $rc)"; exit 1; }
}
