#!/usr/bin/env bash
# Cortex-M7 cross-build check (issue 3): configures the project with
# cmake/toolchains/cortex-m7.cmake (LWRCTL_HOST=OFF, Release) into its own build
# directory, builds lwrctl_firmware (and with it lwrctl_model) and the hal core
# lwrctl_hal, and fails if the static libraries reference heap, exception, I/O or clock
# symbols.
#   scripts/check-embedded-symbols.sh [build-dir]   (default build/cortex-m7-check)
# Incremental: a second run only rebuilds what changed.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
bdir=${1:-$src/build/cortex-m7-check}
jobs=${LWRCTL_CROSS_JOBS:-2}

for tool in arm-none-eabi-g++ arm-none-eabi-nm; do
  command -v "$tool" >/dev/null || { echo "check-embedded-symbols: $tool not found (scripts/deps test)" >&2; exit 1; }
done

if [[ ! -f "$bdir/build.ninja" ]]; then
  cmake -S "$src" -B "$bdir" -G Ninja \
    -DCMAKE_TOOLCHAIN_FILE="$src/cmake/toolchains/cortex-m7.cmake" \
    -DCMAKE_BUILD_TYPE=Release -DLWRCTL_HOST=OFF >"$bdir.configure.log" 2>&1 || {
      cat "$bdir.configure.log" >&2; echo "check-embedded-symbols: configure failed" >&2; exit 1; }
fi
cmake --build "$bdir" --target lwrctl_firmware lwrctl_hal -j "$jobs"

libs=()
for name in liblwrctl_firmware.a liblwrctl_model.a liblwrctl_hal.a; do
  lib=$(find "$bdir" -name "$name" -print -quit)
  [[ -n "$lib" ]] || { echo "check-embedded-symbols: $name not built" >&2; exit 1; }
  libs+=("$lib")
done

# Undefined symbols the embedded libraries must not need (mangled names for 32-bit
# ARM: operator new(unsigned int) = _Znwj, etc.).
forbidden='^(malloc|calloc|realloc|free|_malloc_r|_free_r|_calloc_r|_realloc_r|posix_memalign|aligned_alloc|memalign'
forbidden+='|_Znwj|_Znaj|_ZnwjSt11align_val_t|_ZnajSt11align_val_t|_ZdlPv.*|_ZdaPv.*'
forbidden+='|__cxa_throw|__cxa_allocate_exception|__cxa_begin_catch|__cxa_end_catch|__cxa_rethrow|__gxx_personality_v0|_Unwind_.*|_ZSt[0-9]*__throw_.*'
forbidden+='|__cxa_guard_acquire|__cxa_atexit|__dynamic_cast|_ZTI.*'
forbidden+='|printf|puts|putchar|fwrite|fputs|fputc|fprintf|sprintf|snprintf|vprintf|vfprintf|vsnprintf|fopen|fclose|fflush|write|_write|_write_r|iprintf|siprintf'
forbidden+='|abort|exit|__assert_func|_ZSt4cout|_ZSt4cerr'
forbidden+='|clock|clock_gettime|time|gettimeofday|_gettimeofday|_times)$'

status=0
for lib in "${libs[@]}"; do
  bad=$(arm-none-eabi-nm -u "$lib" | awk '$1 == "U" {print $2}' | sort -u | grep -E "$forbidden" || true)
  if [[ -n "$bad" ]]; then
    echo "check-embedded-symbols: $(basename "$lib") references forbidden symbols:" >&2
    echo "$bad" | sed 's/^/  /' >&2
    status=1
  fi
  defined=$(arm-none-eabi-nm --defined-only "$lib" | grep -c ' [TtWw] ' || true)
  echo "check-embedded-symbols: $(basename "$lib"): $defined code symbols, undefined: $(arm-none-eabi-nm -u "$lib" | awk '$1=="U"{print $2}' | sort -u | tr '\n' ' ')"
done
[[ $status -eq 0 ]] && echo "check-embedded-symbols: OK (no heap, exception, I/O or clock symbols)"
exit $status
