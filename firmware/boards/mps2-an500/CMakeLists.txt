# Board image for the Arm MPS2 AN500 (Cortex-M7, FPv5-D16; QEMU mps2-an500), issue 11:
# one ELF per paper case, lwrctl_board_an500_case{1,2,3}.elf, each running the fixed-input
# run of its case (lwrctl/boards/replay.hpp) on the recorded inputs that the host build
# generates (tests/boards: lwrctl_board_gen_inputs writes recorded_case{1,2,3}.hpp into
# LWRCTL_BOARD_INPUTS_DIR). Added by the top-level CMakeLists.txt for the cortex-m7
# toolchain when LWRCTL_BOARD_INPUTS_DIR is set; tests/boards/run-cortex-m7.sh configures,
# builds and runs it under qemu-system-arm.
set(LWRCTL_BOARD_INPUTS_DIR "" CACHE PATH "Folder with recorded_case{1,2,3}.hpp (host build)")
set(LWRCTL_BOARD_FIT_STATIONS "" CACHE STRING "Collision image only: isolation_stations_per_cycle (measurement)")
if(NOT LWRCTL_BOARD_INPUTS_DIR)
  return()
endif()

# The static stack figures come from the toolchain's -fstack-usage -fcallgraph-info=su
# (cmake/toolchains/cortex-m7.cmake; tests/boards/stack_usage.py reads them).
set(ld ${CMAKE_CURRENT_SOURCE_DIR}/an500.ld)
# Case 4 is the collision run (lwrctl_board_an500_collision.elf: Case III with the collision
# pipeline on, recorded_collision.hpp; tests/boards/run-cortex-m7-collision.sh).
foreach(c 1 2 3 4)
  if(c EQUAL 4)
    set(t lwrctl_board_an500_collision)
  else()
    set(t lwrctl_board_an500_case${c})
  endif()
  add_executable(${t} main.cpp)
  set_target_properties(${t} PROPERTIES SUFFIX .elf LINK_DEPENDS ${ld})
  target_compile_definitions(${t} PRIVATE LWRCTL_BOARD_CASE=${c})
  if(c EQUAL 4 AND LWRCTL_BOARD_FIT_STATIONS)
    # A measurement only (docs/boards.md): the fit's stations per cycle other than the
    # configuration's; the host replay does not follow, so the ctest's comparison fails.
    target_compile_definitions(${t} PRIVATE LWRCTL_BOARD_FIT_STATIONS=${LWRCTL_BOARD_FIT_STATIONS})
  endif()
  target_include_directories(${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../common/include
                                          ${LWRCTL_BOARD_INPUTS_DIR})
  target_link_libraries(${t} PRIVATE lwrctl_firmware)
  lwrctl_embedded(${t})
  # Own startup and vector table (no crt0: an image linked only with rdimon.specs locks up
  # at reset on mps2-an500, its crt0 has no vector table); newlib's libc/libm/libstdc++
  # without any syscall library (no nosys/rdimon): malloc, stdio and the exception
  # runtime need _sbrk/_write/..., so pulling any of them in fails the link.
  target_link_options(${t} PRIVATE -nostartfiles -T ${ld} -Wl,--gc-sections
                      -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${t}.map -Wl,--no-warn-rwx-segments)
endforeach()
