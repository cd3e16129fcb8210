# Firmware step() == the independent reference implementation to 1e-9 (docs/performance.md,
# "Same torques"). The reference (lwrctl_reference) and the set-up shared with the
# benchmark and the callgrind driver (lwrctl_step_cases, step_cases.hpp) live in bench/step.
add_executable(lwrctl_tests_step_reference test_step_reference.cpp)
target_link_libraries(lwrctl_tests_step_reference PRIVATE lwrctl_step_cases lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_step_reference)
gtest_discover_tests(lwrctl_tests_step_reference DISCOVERY_MODE PRE_TEST NO_PRETTY_TYPES)
