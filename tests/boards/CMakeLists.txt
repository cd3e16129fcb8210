# The control boards (issue 11): the fixed-input run of the three paper cases on the host,
# on the emulated Cortex-M7 (qemu-system-arm -M mps2-an500) and on the emulated aarch64
# Linux board (qemu-user), compared with each other; the aarch64 unit tests.
#
# Recorded inputs: lwrctl_board_gen_inputs (host) writes recorded_case{1,2,3}.hpp into the
# build tree from bench/step's seeded closed loop; the host replay and both board builds
# compile them in.
set(LWRCTL_BOARD_INPUTS_DIR ${CMAKE_CURRENT_BINARY_DIR}/recorded)

add_executable(lwrctl_board_gen_inputs gen_inputs.cpp)
target_include_directories(lwrctl_board_gen_inputs PRIVATE ${PROJECT_SOURCE_DIR}/firmware/boards/common/include)
target_link_libraries(lwrctl_board_gen_inputs PRIVATE lwrctl_step_cases)
lwrctl_warnings(lwrctl_board_gen_inputs)

# The headers change only when the inputs do (copy_if_different; restat as byproducts), so a
# rebuilt generator does not rebuild the board images.
set(recorded)
set(stamps)
# recorded_collision.hpp: the collision run of the Cortex-M7 image (gen_inputs.cpp).
foreach(c 1 2 3 collision)
  if(c STREQUAL "collision")
    set(out ${LWRCTL_BOARD_INPUTS_DIR}/recorded_collision.hpp)
  else()
    set(out ${LWRCTL_BOARD_INPUTS_DIR}/recorded_case${c}.hpp)
  endif()
  add_custom_command(OUTPUT ${out}.stamp
                     BYPRODUCTS ${out}
                     COMMAND ${CMAKE_COMMAND} -E make_directory ${LWRCTL_BOARD_INPUTS_DIR}
                     COMMAND lwrctl_board_gen_inputs ${c} ${out}.tmp
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${out}.tmp ${out}
                     COMMAND ${CMAKE_COMMAND} -E touch ${out}.stamp
                     DEPENDS lwrctl_board_gen_inputs
                     COMMENT "Recorded inputs of case ${c} (closed loop on the model plant)")
  list(APPEND recorded ${out})
  list(APPEND stamps ${out}.stamp)
endforeach()
add_custom_target(lwrctl_board_recorded_inputs ALL DEPENDS ${stamps})

# The fixed-input run on the host: the reference output of the board comparisons.
add_executable(lwrctl_board_replay replay_main.cpp)
add_dependencies(lwrctl_board_replay lwrctl_board_recorded_inputs)
target_include_directories(lwrctl_board_replay PRIVATE ${PROJECT_SOURCE_DIR}/firmware/boards/common/include
                                                       ${LWRCTL_BOARD_INPUTS_DIR})
target_link_libraries(lwrctl_board_replay PRIVATE lwrctl_firmware)
lwrctl_warnings(lwrctl_board_replay)

# Cortex-M7: cross build (in the build dir of the symbol check, which it shares), the three
# images under qemu-system-arm -icount shift=0, compared with the host run; skipped (77)
# where qemu-system-arm or the cross compiler is missing.
add_test(NAME boards.cortex_m7_mps2_an500_matches_host
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-cortex-m7.sh ${CMAKE_BINARY_DIR}/cortex-m7-check
                 ${LWRCTL_BOARD_INPUTS_DIR} $<TARGET_FILE:lwrctl_board_replay>
                 ${CMAKE_CURRENT_BINARY_DIR}/cortex-m7)
set_tests_properties(boards.cortex_m7_mps2_an500_matches_host PROPERTIES
                     TIMEOUT 1200 RUN_SERIAL TRUE SKIP_RETURN_CODE 77)

# Cortex-M7 with the collision pipeline on (issues 19 and 23): the collision image
# (lwrctl_board_an500_collision.elf, same cross build dir) on the collision run's inputs,
# compared with the host, and its cost per cycle by docs/boards.md's model: no cycle, free
# or event, above 30 % of 1 ms at 600 MHz (run-cortex-m7-collision.sh, collision_cost.py).
add_test(NAME boards.cortex_m7_collision_pipeline_within_budget
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-cortex-m7-collision.sh ${CMAKE_BINARY_DIR}/cortex-m7-check
                 ${LWRCTL_BOARD_INPUTS_DIR} $<TARGET_FILE:lwrctl_board_replay>
                 ${CMAKE_CURRENT_BINARY_DIR}/cortex-m7-collision)
set_tests_properties(boards.cortex_m7_collision_pipeline_within_budget PROPERTIES
                     TIMEOUT 1800 RUN_SERIAL TRUE SKIP_RETURN_CODE 77)

# aarch64 Linux board: cross build of model, firmware, hal (+ SocketCAN) and their unit
# tests, run under qemu-user; the fixed-input run compared with the host's. Skipped (77)
# where the cross compiler, qemu-user or the GoogleTest source is missing.
add_test(NAME boards.aarch64_qemu_user_unit_tests_and_replay
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-aarch64.sh ${CMAKE_BINARY_DIR}/aarch64-check
                 ${LWRCTL_BOARD_INPUTS_DIR} $<TARGET_FILE:lwrctl_board_replay>
                 ${CMAKE_CURRENT_BINARY_DIR}/aarch64)
set_tests_properties(boards.aarch64_qemu_user_unit_tests_and_replay PROPERTIES
                     TIMEOUT 1800 RUN_SERIAL TRUE SKIP_RETURN_CODE 77)

# The Linux board program (issue 20, firmware/boards/linux): its loop on the in-process
# bus with the emulated drives, time as an input (communication test, verdicts, end of
# run, the board's controller); its configuration files; and its binary: no Bullet,
# nothing of sim_host.
if(TARGET lwrctl-board)
  add_executable(lwrctl_tests_board_linux linux_loop_test.cpp config_file_test.cpp bitrates_test.cpp
                                          controller_file_fields_test.cpp)
  target_compile_definitions(lwrctl_tests_board_linux PRIVATE LWRCTL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(lwrctl_tests_board_linux PRIVATE ${PROJECT_SOURCE_DIR}/tests/emulated
                                                              ${PROJECT_SOURCE_DIR}/firmware/boards/linux/src)
  target_link_libraries(lwrctl_tests_board_linux PRIVATE lwrctl_board_linux lwrctl_firmware lwrctl_emulated
                                                         GTest::gtest_main)
  target_compile_options(lwrctl_tests_board_linux PRIVATE -fno-sanitize=vptr)
  lwrctl_warnings(lwrctl_tests_board_linux)
  gtest_discover_tests(lwrctl_tests_board_linux DISCOVERY_MODE PRE_TEST)

  add_test(NAME boards.linux_program_links_no_simulation
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_board_links.sh $<TARGET_FILE:lwrctl-board>
                   ${CMAKE_READELF} ${CMAKE_NM})
  add_test(NAME boards.linux_program_help COMMAND lwrctl-board --help)
  set_tests_properties(boards.linux_program_help PROPERTIES PASS_REGULAR_EXPRESSION "communication-test")
  add_test(NAME boards.linux_program_bad_files_exit_3
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_board_bad_files.sh $<TARGET_FILE:lwrctl-board>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/bad_files)
endif()
