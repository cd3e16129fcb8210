cmake_minimum_required(VERSION 3.25)
project(lwrctl VERSION 0.1.0 LANGUAGES C CXX)

# Host builds (the default) add the tests, the Bullet simulation and the benchmarks.
# Cross builds (presets cortex-m7, aarch64) build only model/ and firmware/.
option(LWRCTL_HOST "Build host-only parts: tests, sim_host, benchmarks" ON)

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

if(LWRCTL_HOST)
  enable_testing()
  add_subdirectory(model/file)
  add_subdirectory(sim_host)
  add_subdirectory(tests)
  add_subdirectory(bench)
endif()
