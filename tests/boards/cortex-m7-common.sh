# Shared by run-cortex-m7.sh and run-cortex-m7-collision.sh (sourced, after their
# arguments are set: src, bdir, recorded, out, jobs, and me = the script's name for
# messages): the tool checks, the cross build dir's configuration, the symbol check of a
# linked image and one run of an image under qemu-system-arm -M mps2-an500.

# Exit 77 (ctest: skipped) with the reason where a tool is missing.
m7_require_tools() {
  local tool
  for tool in "$@" qemu-system-arm; do
    if ! command -v "$tool" >/dev/null; then
      echo "SKIPPED: $tool not found (scripts/deps test installs it)"
      exit 77
    fi
  done
  if ! qemu-system-arm -M help | grep -q '^mps2-an500'; then
    echo "SKIPPED: this qemu-system-arm has no mps2-an500 machine"
    exit 77
  fi
}

# Configure (or add the recorded inputs to an existing configuration). A build dir
# configured before the toolchain had -fcallgraph-info=su is configured afresh.
m7_configure() {
  if [[ -f "$bdir/CMakeCache.txt" ]] && ! grep -q '^CMAKE_CXX_FLAGS:.*-fcallgraph-info=su' "$bdir/CMakeCache.txt"; then
    rm -f "$bdir/CMakeCache.txt"
  fi
  if [[ ! -f "$bdir/build.ninja" || ! -f "$bdir/CMakeCache.txt" ]] ||
     ! grep -q "^LWRCTL_BOARD_INPUTS_DIR:PATH=$recorded\$" "$bdir/CMakeCache.txt"; then
    mkdir -p "$bdir"
    cmake -S "$src" -B "$bdir" -G Ninja -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/cortex-m7.cmake" \
      -DCMAKE_BUILD_TYPE=Release -DLWRCTL_HOST=OFF -DLWRCTL_BOARD_INPUTS_DIR="$recorded" \
      >"$out/configure.log" 2>&1 || { cat "$out/configure.log"; echo "$me: configure failed"; exit 1; }
  fi
}

# The linked image $1: no allocator, no stdio, no exception runtime, no syscalls.
# Returns 1 (and says which) when it has any.
m7_check_symbols() {
  local forbidden bad
  forbidden='^(malloc|calloc|realloc|free|_malloc_r|_free_r|_sbrk|_sbrk_r|_Znwj|_Znaj|_ZdlPv.*|_ZdaPv.*'
  forbidden+='|__cxa_throw|__cxa_allocate_exception|__gxx_personality_v0|_Unwind_RaiseException'
  forbidden+='|printf|puts|fwrite|fputs|_write|_write_r|_read|_open|_close|_fstat|_isatty|_kill|_getpid|abort|exit|_exit)$'
  bad=$(arm-none-eabi-nm "$1" | awk '{print $NF}' | grep -E "$forbidden" || true)
  if [[ -n "$bad" ]]; then
    echo "$me: $(basename "$1") contains $(echo $bad)"
    return 1
  fi
}

# Runs image $1 with its semihosting output into $2 and qemu's own into $3
# (-icount shift=0: one instruction per ns, deterministic). Returns qemu's exit code.
m7_run() {
  local rc=0
  rm -f "$2"
  timeout 600 qemu-system-arm -M mps2-an500 -nographic -monitor none -serial null \
    -chardev file,id=semihosting,path="$2" \
    -semihosting-config enable=on,target=native,chardev=semihosting -icount shift=0 -kernel "$1" \
    >"$3" 2>&1 || rc=$?
  return $rc
}
