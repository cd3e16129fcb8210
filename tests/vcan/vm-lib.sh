# shellcheck shell=bash
# Shared by tests/vcan/run-in-vm.sh and scripts/vcan-shell: finds QEMU, the Debian
# kernel and its CAN modules, and builds the VM image (plain-ELF kernel + initramfs) into
# a build directory. Nothing is downloaded: the inputs are Debian packages (qemu-system-x86,
# linux-image-amd64, busybox-static, cpio, xz-utils; scripts/deps test installs them).
# The host kernel needs no CAN support: the guest loads the modules from the package.

VM_LIB_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

# Modules loaded by the guest, in dependency order (modinfo -F depends on the Debian 12
# kernel): CAN, CAN_RAW, vcan; the tbf qdisc of the slow bus vcan1; virtio-pci and 9p
# for the host root.
VM_MODULES=(
  net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan
  net/sched/sch_tbf
  drivers/virtio/virtio_ring drivers/virtio/virtio drivers/virtio/virtio_pci_legacy_dev
  drivers/virtio/virtio_pci_modern_dev drivers/virtio/virtio_pci
  net/9p/9pnet net/9p/9pnet_virtio fs/netfs/netfs fs/fscache/fscache fs/9p/9p
)

vm_skip_reason=

# Sets VM_QEMU, VM_KVER, VM_VMLINUZ, VM_BUSYBOX; on failure sets vm_skip_reason and
# returns 1 (the caller reports SKIPPED: the machine lacks a package, the code is fine).
# LWRCTL_VM_QEMU names another QEMU binary (the harness's own skip test uses a missing one).
vm_find_inputs() {
  VM_QEMU=${LWRCTL_VM_QEMU:-$(command -v qemu-system-x86_64 || true)}
  if [[ -z "$VM_QEMU" || ! -x "$VM_QEMU" ]]; then
    vm_skip_reason="qemu-system-x86_64 not found (Debian package qemu-system-x86)"
    return 1
  fi
  local tool
  for tool in cpio xz timeout flock; do
    if ! command -v "$tool" >/dev/null; then
      vm_skip_reason="$tool not found (Debian packages cpio, xz-utils, coreutils, util-linux)"
      return 1
    fi
  done
  VM_BUSYBOX=
  local b
  for b in /bin/busybox /usr/bin/busybox; do
    # The initramfs has no libraries: only a static busybox runs there.
    if [[ -x "$b" ]] && ! LC_ALL=C readelf -l "$b" 2>/dev/null | grep -q 'program interpreter'; then
      VM_BUSYBOX=$b
      break
    fi
  done
  if [[ -z "$VM_BUSYBOX" ]]; then
    vm_skip_reason="no statically linked busybox (Debian package busybox-static)"
    return 1
  fi
  # Newest kernel image that has every module the guest needs.
  VM_KVER=
  VM_VMLINUZ=
  local z ver m ok
  while read -r z; do
    ver=${z#/boot/vmlinuz-}
    ok=1
    for m in "${VM_MODULES[@]}"; do
      [[ -f /lib/modules/$ver/kernel/$m.ko || -f /lib/modules/$ver/kernel/$m.ko.xz ]] || { ok=0; break; }
    done
    if [[ $ok -eq 1 ]]; then
      VM_KVER=$ver
      VM_VMLINUZ=$z
      break
    fi
  done < <(ls -1 /boot/vmlinuz-* 2>/dev/null | sort -rV)
  if [[ -z "$VM_KVER" ]]; then
    vm_skip_reason="no /boot/vmlinuz-* with the CAN, vcan and 9p modules in /lib/modules (Debian package linux-image-amd64)"
    return 1
  fi
  if [[ ! -r "$VM_VMLINUZ" ]]; then
    vm_skip_reason="$VM_VMLINUZ is not readable (Debian installs it mode 0600: run as root)"
    return 1
  fi
  return 0
}

# vm_build_image <dir>: <dir>/vmlinux (or vmlinuz) and <dir>/initramfs.cpio, rebuilt
# only when an input changed; sets VM_KERNEL and VM_INITRD. Safe when two tests build at
# once (ctest -j): the second waits for the first under a lock.
vm_build_image() {
  local dir=$1
  mkdir -p "$dir"
  exec {lock_fd}>"$dir/.lock"
  flock "$lock_fd"
  local stamp
  stamp=$(
    echo "$VM_KVER ${VM_MODULES[*]}"
    stat -c '%n %s %Y' "$VM_VMLINUZ" "$VM_BUSYBOX"
    sha256sum "$VM_LIB_DIR/vm-init.sh" "$VM_LIB_DIR/vm-lib.sh"
  )
  if [[ ! -f "$dir/stamp" || "$(cat "$dir/stamp")" != "$stamp" ]]; then
    echo "lwrctl-vm: building the VM image in $dir (kernel $VM_KVER)"
    rm -rf "$dir/root" "$dir/vmlinux" "$dir/initramfs.cpio" "$dir/stamp"
    # Unpacking the bzImage once to its ELF payload (entered through PVH) saves running
    # its decompressor, emulated, on every boot: about half of the boot time under TCG.
    local off
    off=$(LC_ALL=C grep -obUaP '\xfd7zXZ\x00' "$VM_VMLINUZ" | head -n 1 | cut -d: -f1 || true)
    # xz stops after its stream and tail then dies of SIGPIPE: xz's status is the one
    # that counts, hence no pipefail in the subshell.
    if [[ -n "$off" ]] &&
      (set +o pipefail; tail -c +"$((off + 1))" "$VM_VMLINUZ" | xz -dc --single-stream >"$dir/vmlinux.tmp" 2>/dev/null) &&
      [[ "$(head -c 4 "$dir/vmlinux.tmp" | od -An -tx1 | tr -d ' ')" == 7f454c46 ]]; then
      mv "$dir/vmlinux.tmp" "$dir/vmlinux"
    else
      rm -f "$dir/vmlinux.tmp"
      echo "lwrctl-vm: no xz payload in $VM_VMLINUZ; booting the bzImage (slower)"
    fi
    local root=$dir/root
    mkdir -p "$root"/{bin,dev,proc,sys,host,lib/modules}
    cp "$VM_BUSYBOX" "$root/bin/busybox"
    install -m 0755 "$VM_LIB_DIR/vm-init.sh" "$root/init"
    local m name src
    : >"$root/lib/modules/order"
    for m in "${VM_MODULES[@]}"; do
      name=$(basename "$m")
      src=/lib/modules/$VM_KVER/kernel/$m.ko
      if [[ -f "$src" ]]; then
        cp "$src" "$root/lib/modules/$name.ko"
      else
        xz -dc "$src.xz" >"$root/lib/modules/$name.ko"  # busybox insmod wants plain .ko
      fi
      echo "$name" >>"$root/lib/modules/order"
    done
    (cd "$root" && find . | LC_ALL=C sort | cpio -o -H newc -R 0:0 --quiet) >"$dir/initramfs.cpio"
    echo "$stamp" >"$dir/stamp"
  fi
  if [[ -f "$dir/vmlinux" ]]; then VM_KERNEL=$dir/vmlinux; else VM_KERNEL=$VM_VMLINUZ; fi
  VM_INITRD=$dir/initramfs.cpio
  flock -u "$lock_fd"
  exec {lock_fd}>&-
}

# Common QEMU arguments: software emulation (no /dev/kvm needed), one CPU (the pc
# machine; microvm hangs with this kernel), the host root read-only over 9p.
vm_qemu_args() {
  VM_QEMU_ARGS=(
    -accel tcg -cpu max -m 512 -smp 1 -nographic -nodefaults -no-user-config
    -fw_cfg name=etc/sercon-port,string=0  # SeaBIOS: no screen-control codes on the console
    -nic none -no-reboot -device isa-debug-exit,iobase=0xf4,iosize=0x01
    -kernel "$VM_KERNEL" -initrd "$VM_INITRD"
    -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap
  )
}
