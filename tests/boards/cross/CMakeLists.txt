# Unit tests of model/, firmware/ and hal/ on the aarch64 Linux board (issue 11), added by
# the top-level CMakeLists.txt for cross builds with LWRCTL_CROSS_TESTS (preset
# aarch64-linux); ctest runs them under qemu-user (CMAKE_CROSSCOMPILING_EMULATOR, toolchain
# file). tests/boards/run-aarch64.sh configures, builds and runs this from scripts/test.
#
# GoogleTest: Debian's libgtest-dev is built for the host only; Debian ships its source in
# /usr/src/googletest (same package), built here with the cross compiler.
set(LWRCTL_GTEST_SOURCE /usr/src/googletest CACHE PATH "GoogleTest source tree (Debian: libgtest-dev)")
if(NOT EXISTS ${LWRCTL_GTEST_SOURCE}/CMakeLists.txt)
  message(FATAL_ERROR "LWRCTL_CROSS_TESTS: no GoogleTest source in ${LWRCTL_GTEST_SOURCE} (apt-get install libgtest-dev)")
endif()
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
set(BUILD_GMOCK ON CACHE BOOL "" FORCE)
add_subdirectory(${LWRCTL_GTEST_SOURCE} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL SYSTEM)
# (googletest's own CMakeLists.txt defines GTest::gtest, GTest::gtest_main, GTest::gmock.)
include(GoogleTest)

# The host's test folders as they are (shared support, firmware, hal); the model's KDL and
# dual-number suites need Orocos KDL, which Debian builds for the host only: the model's
# heap-freedom and sincos suites run here.
add_subdirectory(${PROJECT_SOURCE_DIR}/tests/support ${CMAKE_BINARY_DIR}/tests/support)
add_subdirectory(${PROJECT_SOURCE_DIR}/tests/firmware ${CMAKE_BINARY_DIR}/tests/firmware)
add_subdirectory(${PROJECT_SOURCE_DIR}/tests/hal ${CMAKE_BINARY_DIR}/tests/hal)

set(model_tests ${PROJECT_SOURCE_DIR}/tests/model)
add_executable(lwrctl_tests_model_board ${model_tests}/test_model_alloc.cpp ${model_tests}/test_model_sincos.cpp)
target_link_libraries(lwrctl_tests_model_board PRIVATE lwrctl_model lwrctl_model_gen lwrctl_test_alloc GTest::gtest_main)
target_compile_definitions(lwrctl_tests_model_board PRIVATE EIGEN_RUNTIME_NO_MALLOC)
lwrctl_warnings(lwrctl_tests_model_board)
gtest_discover_tests(lwrctl_tests_model_board DISCOVERY_MODE PRE_TEST)

# The fixed-input run (the host's recorded inputs), compared with the host by run-aarch64.sh.
set(LWRCTL_BOARD_INPUTS_DIR "" CACHE PATH "Folder with recorded_case{1,2,3}.hpp (host build)")
if(LWRCTL_BOARD_INPUTS_DIR)
  add_executable(lwrctl_board_replay ${CMAKE_CURRENT_SOURCE_DIR}/../replay_main.cpp)
  target_include_directories(lwrctl_board_replay PRIVATE ${PROJECT_SOURCE_DIR}/firmware/boards/common/include
                                                         ${LWRCTL_BOARD_INPUTS_DIR})
  target_link_libraries(lwrctl_board_replay PRIVATE lwrctl_firmware)
  lwrctl_warnings(lwrctl_board_replay)
endif()

# The board program (issue 20, firmware/boards/linux) as cross-built: no Bullet, nothing
# of sim_host in it (the host suite's check, with the cross binutils), and it runs under
# qemu-user (--help).
if(TARGET lwrctl-board)
  add_test(NAME boards.linux_program_links_no_simulation
           COMMAND ${PROJECT_SOURCE_DIR}/tests/boards/check_board_links.sh $<TARGET_FILE:lwrctl-board>
                   ${CMAKE_READELF} ${CMAKE_NM})
  add_test(NAME boards.linux_program_help COMMAND lwrctl-board --help)
  set_tests_properties(boards.linux_program_help PROPERTIES PASS_REGULAR_EXPRESSION "communication-test")
endif()
