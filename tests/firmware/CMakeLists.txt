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
