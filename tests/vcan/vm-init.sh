#!/bin/busybox sh
# /init of the lwrctl vcan VM (built by tests/vcan/vm-lib.sh): loads the CAN modules,
# creates the virtual buses, mounts the host's root read-only over 9p at /host, then
#  - lwrctl.mode=run:   runs <lwrctl.out>/run.sh chrooted into the host root (the
#                       writable share <lwrctl.out> is mounted over the same path, so
#                       paths are the host's) and reports its exit status;
#  - lwrctl.mode=shell: an interactive bash of the host root (chroot) on the console;
#    lwrctl.mode=busybox: a busybox shell in the initramfs (scripts/vcan-shell).
# The result leaves the guest two ways, so that a lost console line or a VM that died
# without reporting can be told from a pass: the line "LWRCTL-VM-DONE rc=N" and the byte
# N written to the isa-debug-exit port 0xf4 (QEMU then exits with 2*N+1).
/bin/busybox mount -t devtmpfs devtmpfs /dev
# The initramfs has no /dev/console node (building it would need root), so the kernel
# started us without a console: take it now that devtmpfs has one.
exec </dev/console >/dev/console 2>&1
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys

uptime_s() { cut -d' ' -f1 /proc/uptime; }

report() {
  rc=$1
  [ "$rc" -gt 127 ] && rc=127  # 2*N+1 must stay a valid exit status of QEMU
  printf '\nLWRCTL-VM-DONE rc=%s uptime=%s\n' "$rc" "$(uptime_s)"
  printf "\\$(printf %o "$rc")" | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null
  poweroff -f  # only reached without isa-debug-exit: end the VM all the same
}

mode=run
out=
term=vt100
rows=
cols=
for arg in $(cat /proc/cmdline); do
  case "$arg" in
    lwrctl.mode=*) mode=${arg#*=} ;;
    lwrctl.out=*) out=${arg#*=} ;;
    lwrctl.term=*) term=${arg#*=} ;;
    lwrctl.rows=*) rows=${arg#*=} ;;
    lwrctl.cols=*) cols=${arg#*=} ;;
  esac
done

# Modules in dependency order (the list comes from vm-lib.sh).
while read -r m; do
  insmod "/lib/modules/$m.ko" || { echo "lwrctl-vm: insmod $m failed"; report 120; }
done </lib/modules/order

# vcan0: the test bus, CAN FD capable (MTU 72 = sizeof(struct canfd_frame)).
# vcan1: a slow bus. vcan forwards every frame at once and never fills its queue, so
# vcan1 gets a token bucket that lets 4 frames a second through, behind a queue of a few
# frames: what a real controller with a full transmit FIFO looks like to a sender
# (ENOBUFS once the queue is full).
# vcan2: a second CAN FD bus, for the arm's two-bus layout (joints 5-7 and the sensor).
for dev in vcan0 vcan1 vcan2; do
  { ip link add dev $dev type vcan && ip link set $dev mtu 72 && ip link set $dev up; } ||
    { echo "lwrctl-vm: cannot create $dev"; report 121; }
done

mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 hostroot /host ||
  { echo "lwrctl-vm: cannot mount the host root (9p)"; report 122; }
mount -t proc proc /host/proc
mount -t sysfs sysfs /host/sys
mount -t devtmpfs devtmpfs /host/dev
# busybox's tc has no tbf: the host's iproute2 sets it up (full path: busybox's chroot
# prefers its own applets to a command found in PATH).
chroot /host /usr/sbin/tc qdisc add dev vcan1 root tbf rate 512bit burst 256 limit 160 ||
  { echo "lwrctl-vm: cannot set the qdisc of vcan1 (tc from iproute2 on the host)"; report 123; }

if [ -n "$out" ]; then
  mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 out "/host$out" ||
    { echo "lwrctl-vm: cannot mount the writable share at $out"; report 125; }
fi

case "$mode" in
  shell | busybox)
    # A serial line has no window size: the host's comes on the command line.
    [ -n "$rows" ] && [ -n "$cols" ] && stty rows "$rows" cols "$cols"
    cat <<BANNER

lwrctl vcan VM: vcan0 and vcan2 (CAN FD, MTU 72) and vcan1 (slow bus: 4 frames/s behind
a queue of 10) are up. ${out:+$out is writable (shared with the host). }Exit the shell to power off.
BANNER
    if [ "$mode" = busybox ]; then
      echo "busybox shell; the host's root is at /host (chroot /host /bin/bash for its tools)"
      setsid cttyhack sh
    else
      echo "bash of the host's root (chroot, read-only): candump -L vcan0 & beside your binary"
      setsid cttyhack chroot /host /usr/bin/env -i TERM="$term" HOME=/root \
        PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin ${out:+TMPDIR=$out} \
        /bin/bash --norc -i
    fi
    report 0
    ;;
esac

[ -n "$out" ] || { echo "lwrctl-vm: no lwrctl.out= on the kernel command line"; report 124; }
printf '\nLWRCTL-VM-BOOTED uptime=%s\n' "$(uptime_s)"  # own line: the BIOS leaves none
chroot /host /bin/bash "$out/run.sh"
rc=$?
umount "/host$out"
report $rc
