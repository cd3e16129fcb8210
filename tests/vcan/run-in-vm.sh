#!/usr/bin/env bash
# Runs one command inside a small QEMU VM whose kernel has SocketCAN (vcan0, vcan1), for
# tests that need CAN when the host kernel has none. The command runs chrooted into the
# host's root (shared read-only over 9p), so the project's binaries run unchanged.
#
#   tests/vcan/run-in-vm.sh --image DIR --out DIR [--timeout S] [--expect-rc N] -- CMD [ARG...]
#
# --image: where the VM image is built (once; a build directory). --out: a writable
# directory shared with the guest, mounted there at the same path; it holds run.sh, the
# console log, and whatever the command writes (TMPDIR points there). In the guest the
# command sees LWRCTL_VCAN_REQUIRED=1 (a test that finds no CAN there must fail, not skip).
#
# Exit status: 0 when the command exited with N (default 0) and the guest reported it
# both on the console and through the isa-debug-exit port; 1 when it exited otherwise;
# 2 when the VM did not report (kernel panic, timeout, QEMU error); 77 = SKIPPED, with
# the reason on stdout, when QEMU, the kernel or its modules are not installed.
set -euo pipefail

image= out= timeout_s=240 expect_rc=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --image) image=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --timeout) timeout_s=$2; shift 2 ;;
    --expect-rc) expect_rc=$2; shift 2 ;;
    --) shift; break ;;
    *) echo "run-in-vm: unknown option $1" >&2; exit 2 ;;
  esac
done
if [[ -z "$image" || -z "$out" || $# -eq 0 ]]; then
  echo "usage: run-in-vm.sh --image DIR --out DIR [--timeout S] [--expect-rc N] -- CMD [ARG...]" >&2
  exit 2
fi

# shellcheck source=vm-lib.sh
source "$(dirname "$0")/vm-lib.sh"
if ! vm_find_inputs; then
  echo "SKIPPED: $vm_skip_reason"
  exit 77
fi

mkdir -p "$out"
out=$(cd "$out" && pwd -P)
if [[ "$out" =~ [[:space:]] ]]; then
  echo "run-in-vm: the out directory must not contain blanks (kernel command line): $out" >&2
  exit 2
fi
rm -f "$out/console.log" "$out/run.sh"

vm_build_image "$image"
vm_qemu_args

# The guest's bash runs this inside the chroot: the host's paths, the host's PATH.
{
  echo "cd $(printf %q "$PWD") || exit 126"
  echo "export LWRCTL_VCAN_REQUIRED=1 TMPDIR=$(printf %q "$out") HOME=$(printf %q "$out")"
  echo "export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8"
  printf 'exec'
  printf ' %q' "$@"
  echo
} >"$out/run.sh"

# Console to stdout and console.log as it comes (no pipe buffer in between), with the
# host's time of the boot marker: the boot time then includes QEMU and the firmware.
log_console() {
  local line
  rm -f "$1/booted.host"
  while IFS= read -r line || [[ -n "$line" ]]; do
    line=${line%$'\r'}
    # QEMU's note on the fw_cfg name SeaBIOS reads (vm-lib.sh): expected, not news.
    [[ "$line" == *"etc/sercon-port"*"should be prefixed"* ]] && continue
    printf '%s\n' "$line"
    printf '%s\n' "$line" >&3
    [[ "$line" == *LWRCTL-VM-BOOTED* ]] && date +%s.%N >"$1/booted.host"
  done 3>"$1/console.log"
}

start=$(date +%s.%N)
set +e
timeout --kill-after=5 "$timeout_s" "$VM_QEMU" "${VM_QEMU_ARGS[@]}" \
  -serial stdio -monitor none \
  -virtfs "local,path=$out,mount_tag=out,security_model=none,multidevs=remap" \
  -append "console=ttyS0 quiet panic=-1 lwrctl.mode=run lwrctl.out=$out" \
  </dev/null 2>&1 | log_console "$out"
qemu_rc=${PIPESTATUS[0]}
set -e
end=$(date +%s.%N)

booted=$(sed -nE 's/.*LWRCTL-VM-BOOTED uptime=([0-9.]+).*/\1/p' "$out/console.log" | tail -n 1)
done_line=$(grep -oE 'LWRCTL-VM-DONE rc=[0-9]+ uptime=[0-9.]+' "$out/console.log" | tail -n 1 || true)
reported=$(sed -E 's/^LWRCTL-VM-DONE rc=([0-9]+).*/\1/' <<<"$done_line")
finished=$(sed -nE 's/.* uptime=([0-9.]+).*/\1/p' <<<"$done_line")
wall=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", b - a }')
if [[ -n "$booted" && -n "$finished" && -f "$out/booted.host" ]]; then
  awk -v b="$booted" -v f="$finished" -v w="$wall" -v s="$start" -v h="$(cat "$out/booted.host")" \
    'BEGIN { printf "lwrctl-vm: boot %.1f s (wall, from QEMU start; kernel+init %.1f s on the guest clock), command %.1f s, total wall %s s\n", h - s, b, f - b, w }'
else
  echo "lwrctl-vm: wall ${wall} s"
fi

case "$qemu_rc" in
  124 | 137)
    echo "lwrctl-vm: FAILED: timeout after ${timeout_s} s (console above)"
    exit 2 ;;
  0)
    echo "lwrctl-vm: FAILED: the guest ended without reporting (kernel panic? console above)"
    exit 2 ;;
esac
if ((qemu_rc % 2 == 0)); then
  echo "lwrctl-vm: FAILED: QEMU exited with $qemu_rc (an error of QEMU itself)"
  exit 2
fi
guest_rc=$(((qemu_rc - 1) / 2))
if [[ "$reported" != "$guest_rc" ]]; then
  echo "lwrctl-vm: FAILED: exit port says rc=$guest_rc, console says '${done_line:-nothing}'"
  exit 2
fi
if ((guest_rc >= 120 && guest_rc <= 125)); then
  echo "lwrctl-vm: FAILED: the VM set-up failed (code $guest_rc, see the lwrctl-vm line above)"
  exit 2
fi
if [[ "$guest_rc" != "$expect_rc" ]]; then
  echo "lwrctl-vm: FAILED: the command exited with $guest_rc, expected $expect_rc"
  exit 1
fi
echo "lwrctl-vm: passed (the command exited with $guest_rc, as expected)"
exit 0
