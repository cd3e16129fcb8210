# 64-bit ARM Linux control board (e.g. a Cortex-A53/A72 running the SocketCAN HAL),
# Debian's g++-aarch64-linux-gnu. Builds the embedded libraries (model, firmware, hal with
# the SocketCAN port) and, with LWRCTL_CROSS_TESTS (preset aarch64-linux), their unit tests,
# which ctest runs under qemu-user with the sysroot of Debian's cross libraries.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
# -ffp-contract=off: GCC contracts a*b+c into FMADD by default in C++ on aarch64; off, the
# board computes the same IEEE operations as the host's default x86-64 build (no FMA),
# which the fixed-input comparison and vcan.board_aarch64_matches_x86 rely on
# (docs/boards.md). aarch64-unfused-neon.h, included first in every C++ file, does the
# same for the fused NEON intrinsics that Eigen calls by name (the option cannot reach
# them). An existing build dir keeps its cached flags: configure it afresh (cmake --fresh;
# the test scripts do when the flags lack the header).
# The embedded libraries get -fno-exceptions -fno-rtti from lwrctl_embedded(); the unit tests
# and GoogleTest are compiled as on the host (the allocation counter's operator new throws).
set(CMAKE_C_FLAGS_INIT "-ffp-contract=off")
set(CMAKE_CXX_FLAGS_INIT "-ffp-contract=off -include ${CMAKE_CURRENT_LIST_DIR}/aarch64-unfused-neon.h")

set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

# Test executables run under qemu-user (Debian qemu-user-static or qemu-user), loading the
# dynamic libraries from the cross sysroot.
find_program(LWRCTL_QEMU_AARCH64 NAMES qemu-aarch64-static qemu-aarch64)
if(LWRCTL_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${LWRCTL_QEMU_AARCH64} -L /usr/aarch64-linux-gnu)
endif()
