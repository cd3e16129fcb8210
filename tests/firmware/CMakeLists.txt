# Firmware tests (issue 3): pure math on random data, the model as the plant in
# closed loop, the observer discretizations, safety, zero heap, and the Cortex-M7
# cross-build check. All link the shipped controllers (lwrctl_firmware); the plant, the
# rig and the case names of the typed suites come from tests/support.

add_executable(lwrctl_tests_firmware_math test_projection.cpp)
target_link_libraries(lwrctl_tests_firmware_math PRIVATE lwrctl_firmware lwrctl_test_support
                                                         lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_firmware_math)
gtest_discover_tests(lwrctl_tests_firmware_math DISCOVERY_MODE PRE_TEST NO_PRETTY_TYPES)

add_executable(lwrctl_tests_firmware_loop test_closed_loop.cpp test_observer.cpp test_config_ranges.cpp
                                          test_glitches.cpp test_stale_data.cpp
                                          test_collision.cpp test_sensing.cpp test_estimator.cpp
                                          test_config_fields.cpp)
target_link_libraries(lwrctl_tests_firmware_loop PRIVATE lwrctl_firmware lwrctl_test_support
                                                         lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_firmware_loop)
gtest_discover_tests(lwrctl_tests_firmware_loop DISCOVERY_MODE PRE_TEST NO_PRETTY_TYPES)

# Safety and zero heap, on the shipped object code of lwrctl_firmware: the allocation
# counter (lwrctl_test_alloc) counts every heap entry point of the process. The test's own
# translation units are compiled under EIGEN_RUNTIME_NO_MALLOC with Eigen's assertions on
# (-UNDEBUG), for what they instantiate themselves.
add_executable(lwrctl_tests_firmware_safety test_safety.cpp test_alloc_counter.cpp)
target_link_libraries(lwrctl_tests_firmware_safety PRIVATE lwrctl_firmware lwrctl_test_support
                                                           lwrctl_test_alloc lwrctl_test_main)
target_compile_definitions(lwrctl_tests_firmware_safety PRIVATE EIGEN_RUNTIME_NO_MALLOC)
target_compile_options(lwrctl_tests_firmware_safety PRIVATE -UNDEBUG)
lwrctl_warnings(lwrctl_tests_firmware_safety)
gtest_discover_tests(lwrctl_tests_firmware_safety DISCOVERY_MODE PRE_TEST NO_PRETTY_TYPES)

# Cortex-M7 cross build of model/ + firmware/ and its symbol check (own build dir,
# incremental); fails if the cross compiler is missing.
add_test(NAME firmware.cortex_m7_cross_build_no_heap_io_exceptions
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-embedded-symbols.sh
                 ${CMAKE_BINARY_DIR}/cortex-m7-check)
set_tests_properties(firmware.cortex_m7_cross_build_no_heap_io_exceptions PROPERTIES
                     TIMEOUT 1200 RUN_SERIAL TRUE)

# The stability region of the sampled joint-space loops (config.hpp, limits): the
# script's constants are the header's, and the design claim (stable with a gain margin
# above 1 for delays up to 2 cycles and plants from 0.6x the model up) holds.
add_test(NAME firmware.stability_region_matches_limits
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/stability-margin
                 --check-limits ${PROJECT_SOURCE_DIR}/firmware/include/lwrctl/firmware/config.hpp)
