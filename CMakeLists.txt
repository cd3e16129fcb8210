cmake_minimum_required(VERSION 3.25)
project(lwrctl VERSION 0.1.0 LANGUAGES C CXX)

# Host builds (the default) add the tests, the Bullet simulation and the benchmarks.
# Cross builds (presets cortex-m7, aarch64) build only model/ and firmware/.
option(LWRCTL_HOST "Build host-only parts: tests, sim_host, benchmarks" ON)
option(LWRCTL_CROSS_TESTS "Cross builds for a Linux board: the unit tests of model, firmware, hal (run under qemu-user)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(LwrctlTargets)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_subdirectory(model)
add_subdirectory(firmware)
add_subdirectory(hal)
# Control boards (issue 11): the Cortex-M7 image (cross build, tests/boards runs it).
if(NOT LWRCTL_HOST AND CMAKE_SYSTEM_PROCESSOR STREQUAL "cortex-m7")
  add_subdirectory(firmware/boards/mps2-an500)
endif()
if(NOT LWRCTL_HOST AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  add_subdirectory(hal/ports/socketcan ${CMAKE_BINARY_DIR}/hal/ports/socketcan)
  add_subdirectory(firmware/boards/linux)  # the board program lwrctl-board (issue 20)
  if(LWRCTL_CROSS_TESTS)
    enable_testing()
    add_subdirectory(tests/boards/cross)
  endif()
endif()

if(LWRCTL_HOST)
  enable_testing()
  # The Linux board program and its library (issue 20); sim_host's lwrctl-ctrl uses it.
  if(TARGET lwrctl_hal_socketcan)
    add_subdirectory(firmware/boards/linux)
  endif()
  add_subdirectory(model/file)
  add_subdirectory(sim_host)
  add_subdirectory(tests)
  add_subdirectory(bench)
  add_subdirectory(python)  # the lwrctl Python module (issue 21), skipped without pybind11-dev
endif()
