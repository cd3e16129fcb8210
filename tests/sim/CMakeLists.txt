# Plant, scenario and closed-loop case tests (shortened scenarios: the set runs in a
# few seconds to a minute in Release).
add_executable(lwrctl_tests_sim_plant plant_test.cpp)
target_link_libraries(lwrctl_tests_sim_plant PRIVATE lwrctl_sim GTest::gtest_main)
lwrctl_warnings(lwrctl_tests_sim_plant)
gtest_discover_tests(lwrctl_tests_sim_plant DISCOVERY_MODE PRE_TEST)

# Cross-check against the generated analytic model (both implementations at once).
add_executable(lwrctl_tests_sim_plant_model plant_model_test.cpp)
target_link_libraries(lwrctl_tests_sim_plant_model PRIVATE lwrctl_sim lwrctl_model GTest::gtest_main)
lwrctl_warnings(lwrctl_tests_sim_plant_model)
gtest_discover_tests(lwrctl_tests_sim_plant_model DISCOVERY_MODE PRE_TEST)
