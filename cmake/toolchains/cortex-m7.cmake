# Cortex-M7 with double-precision FPU (e.g. STM32H7), Debian's gcc-arm-none-eabi
# with libstdc++-arm-none-eabi-newlib. Builds static libraries only.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR cortex-m7)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(LWRCTL_MCU_FLAGS "-mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb")
# -ffp-contract=off: no fused multiply-add contraction (GCC contracts by default in C++ where
# the FPU has VFMA, which FPv5 has), so the board computes the same IEEE operations as the
# host's default x86-64 build, which has no FMA (the board comparisons, docs/boards.md).
# -fstack-usage -fcallgraph-info=su: per-object stack frames and call graphs (.su, .ci beside
# the objects) for the static stack figure of step() (tests/boards/stack_usage.py); they do
# not change the code.
set(LWRCTL_MCU_OPT "-ffunction-sections -fdata-sections -ffp-contract=off -fstack-usage -fcallgraph-info=su")
set(CMAKE_C_FLAGS_INIT "${LWRCTL_MCU_FLAGS} ${LWRCTL_MCU_OPT}")
set(CMAKE_CXX_FLAGS_INIT "${LWRCTL_MCU_FLAGS} ${LWRCTL_MCU_OPT} -fno-exceptions -fno-rtti -fno-threadsafe-statics")

# Eigen is a header-only host package; let find_package see /usr/share/eigen3.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
