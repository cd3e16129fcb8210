#!/usr/bin/env bash
# boards.linux_program_links_no_simulation (issue 20 item 1): the board program links
# model, firmware, hal and the SocketCAN port only. Its dynamic NEEDED entries are the C
# and C++ runtime (no Bullet, no other library), and no symbol of the simulation is in it:
# nothing of Bullet (bt*, Bullet's classes) nor of lwrctl::sim / lwrctl::emulated.
#   check_board_links.sh BINARY READELF NM
set -euo pipefail
bin=$1 readelf=${2:-readelf} nm=${3:-nm}
[[ -x "$bin" ]] || { echo "no executable $bin"; exit 1; }
status=0
needed=$("$readelf" -d "$bin" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
echo "NEEDED: $(echo $needed)"
[[ -n "$needed" ]] || { echo "no NEEDED entries read (not a dynamic executable?)"; status=1; }
for lib in $needed; do
  case "$lib" in
    libstdc++.so.*|libm.so.*|libgcc_s.so.*|libc.so.*|ld-linux*.so.*) ;;
    *) echo "unexpected library: $lib"; status=1 ;;
  esac
done
syms=$("$nm" -C "$bin")
n=$(grep -c . <<<"$syms")
[[ "$n" -gt 1000 ]] || { echo "only $n symbols: a stripped binary cannot be checked"; exit 1; }
bad=$(grep -E 'lwrctl::sim::|lwrctl::emulated::|btDiscreteDynamicsWorld|btMultiBody|btCollision|btRigidBody|[^A-Za-z_]bt[A-Z][A-Za-z]+::' <<<"$syms" | head -5 || true)
if [[ -n "$bad" ]]; then
  echo "simulation symbols in the board program:"
  echo "$bad"
  status=1
fi
# It is the board program: the loop and the firmware controller are in it.
grep -q 'lwrctl::board::run_loop' <<<"$syms" || { echo "lwrctl::board::run_loop not found"; status=1; }
grep -q 'lwrctl::firmware::Controller<' <<<"$syms" || { echo "lwrctl::firmware::Controller not found"; status=1; }
[[ $status -eq 0 ]] && echo "ok: $n symbols, none of Bullet or sim_host"
exit $status
