# Firmware tests (issue 3): pure math on random data, the model as the plant in
# closed loop, the observer discretizations, safety, zero heap, and the Cortex-M7
# cross-build check.

add_executable(lwrctl_tests_firmware_math test_projection.cpp)
target_link_libraries(lwrctl_tests_firmware_math PRIVATE lwrctl_firmware GTest::gtest_main)
lwrctl_warnings(lwrctl_tests_firmware_math)
gtest_discover_tests(lwrctl_tests_firmware_math DISCOVERY_MODE PRE_TEST)

add_executable(lwrctl_tests_firmware_loop test_closed_loop.cpp test_observer.cpp)
target_link_libraries(lwrctl_tests_firmware_loop PRIVATE lwrctl_firmware GTest::gtest_main)
lwrctl_warnings(lwrctl_tests_firmware_loop)
gtest_discover_tests(lwrctl_tests_firmware_loop DISCOVERY_MODE PRE_TEST)

# Safety and zero heap: compiles its own controller instantiations under
# EIGEN_RUNTIME_NO_MALLOC with Eigen's assertions on (-UNDEBUG), so it links
# lwrctl_model but not lwrctl_firmware.
add_executable(lwrctl_tests_firmware_safety test_safety.cpp)
target_include_directories(lwrctl_tests_firmware_safety PRIVATE
  $<TARGET_PROPERTY:lwrctl_firmware,INTERFACE_INCLUDE_DIRECTORIES>)
target_link_libraries(lwrctl_tests_firmware_safety PRIVATE lwrctl_model lwrctl_test_alloc
                                                           GTest::gtest_main)
target_compile_definitions(lwrctl_tests_firmware_safety PRIVATE EIGEN_RUNTIME_NO_MALLOC
                                                                LWRCTL_FIRMWARE_NO_EXTERN_TEMPLATES)
target_compile_options(lwrctl_tests_firmware_safety PRIVATE -UNDEBUG)
lwrctl_warnings(lwrctl_tests_firmware_safety)
gtest_discover_tests(lwrctl_tests_firmware_safety DISCOVERY_MODE PRE_TEST)

# Cortex-M7 cross build of model/ + firmware/ and its symbol check (own build dir,
# incremental); fails if the cross compiler is missing.
add_test(NAME firmware.cortex_m7_cross_build_no_heap_io_exceptions
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-embedded-symbols.sh
                 ${CMAKE_BINARY_DIR}/cortex-m7-check)
set_tests_properties(firmware.cortex_m7_cross_build_no_heap_io_exceptions PROPERTIES
                     TIMEOUT 1200 RUN_SERIAL TRUE)
