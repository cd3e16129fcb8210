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

# Closed-loop cases and scenario handling (need the controller).
if(TARGET lwrctl-sim)
  add_executable(lwrctl_tests_sim_cases cases_test.cpp)
  target_link_libraries(lwrctl_tests_sim_cases PRIVATE lwrctl_sim GTest::gtest_main)
  lwrctl_warnings(lwrctl_tests_sim_cases)
  gtest_discover_tests(lwrctl_tests_sim_cases DISCOVERY_MODE PRE_TEST)

  add_executable(lwrctl_tests_sim_scenario scenario_test.cpp)
  target_link_libraries(lwrctl_tests_sim_scenario PRIVATE lwrctl_sim GTest::gtest_main)
  target_compile_definitions(lwrctl_tests_sim_scenario PRIVATE LWRCTL_SIM_EXE="$<TARGET_FILE:lwrctl-sim>")
  add_dependencies(lwrctl_tests_sim_scenario lwrctl-sim)
  lwrctl_warnings(lwrctl_tests_sim_scenario)
  gtest_discover_tests(lwrctl_tests_sim_scenario DISCOVERY_MODE PRE_TEST)
endif()

# Issue 8 section 3 (a wrong or missing result is never a success), the random-scenario
# fuzzer and the runner's pieces (sim_host/src: ground truth, statistics, transport).
if(TARGET lwrctl-sim)
  foreach(name robustness fuzz ground_truth collision)
    add_executable(lwrctl_tests_sim_${name} ${name}_test.cpp)
    target_link_libraries(lwrctl_tests_sim_${name} PRIVATE lwrctl_sim GTest::gtest_main)
    target_include_directories(lwrctl_tests_sim_${name} PRIVATE ${PROJECT_SOURCE_DIR}/sim_host/src)
    target_compile_definitions(lwrctl_tests_sim_${name} PRIVATE LWRCTL_SIM_EXE="$<TARGET_FILE:lwrctl-sim>")
    add_dependencies(lwrctl_tests_sim_${name} lwrctl-sim)
    lwrctl_warnings(lwrctl_tests_sim_${name})
    gtest_discover_tests(lwrctl_tests_sim_${name} DISCOVERY_MODE PRE_TEST)
  endforeach()
endif()

# The collision study's clairvoyant detection bound (sim_host/src/studies/detection_bound.hpp).
if(TARGET lwrctl-sim)
  add_executable(lwrctl_tests_sim_detection_bound detection_bound_test.cpp)
  target_link_libraries(lwrctl_tests_sim_detection_bound PRIVATE lwrctl_sim GTest::gtest_main)
  target_include_directories(lwrctl_tests_sim_detection_bound PRIVATE ${PROJECT_SOURCE_DIR}/sim_host/src)
  lwrctl_warnings(lwrctl_tests_sim_detection_bound)
  gtest_discover_tests(lwrctl_tests_sim_detection_bound DISCOVERY_MODE PRE_TEST)
endif()

# The randomized robustness study (issue 18) on a seed derived from the commit.
if(TARGET lwrctl-sim)
  add_test(NAME sim.robustness_study
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/robustness_study.sh $<TARGET_FILE:lwrctl-sim>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/robustness_study 12)
  set_tests_properties(sim.robustness_study PROPERTIES LABELS sim PROCESSORS 2 TIMEOUT 900)
endif()

# The collision study (issue 19) on a seed derived from the commit: the design's guarantees
# with exact sensors and with sensor noise.
if(TARGET lwrctl-sim)
  add_test(NAME sim.collision_study
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/collision_study.sh $<TARGET_FILE:lwrctl-sim>
                   ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/collision_study 24)
  set_tests_properties(sim.collision_study PROPERTIES LABELS sim PROCESSORS 2 TIMEOUT 900)
endif()

# The cases through the CANopen transport (issue 9 section 4).
if(TARGET lwrctl-sim)
  add_executable(lwrctl_tests_sim_canopen canopen_test.cpp)
  target_link_libraries(lwrctl_tests_sim_canopen PRIVATE lwrctl_sim GTest::gtest_main)
  lwrctl_warnings(lwrctl_tests_sim_canopen)
  gtest_discover_tests(lwrctl_tests_sim_canopen DISCOVERY_MODE PRE_TEST)
endif()

# CANopen conformance of the host programs' bus logic (issue 20 item 5): lwrctl-ctrl's
# end-of-run sequence against its documentation, the facade's error messages; on the
# in-process bus with the emulated nodes (tests/emulated/emu_rig.hpp).
if(TARGET lwrctl-sim)
  add_executable(lwrctl_tests_sim_conformance conformance_test.cpp)
  target_link_libraries(lwrctl_tests_sim_conformance PRIVATE lwrctl_sim GTest::gtest_main)
  target_include_directories(lwrctl_tests_sim_conformance PRIVATE ${PROJECT_SOURCE_DIR}/sim_host/src
                                                                  ${PROJECT_SOURCE_DIR}/tests/emulated)
  if(TARGET lwrctl-ctrl)
    target_compile_definitions(lwrctl_tests_sim_conformance PRIVATE LWRCTL_CTRL_EXE="$<TARGET_FILE:lwrctl-ctrl>")
    add_dependencies(lwrctl_tests_sim_conformance lwrctl-ctrl)
  endif()
  target_compile_options(lwrctl_tests_sim_conformance PRIVATE -fno-sanitize=vptr)
  lwrctl_warnings(lwrctl_tests_sim_conformance)
  gtest_discover_tests(lwrctl_tests_sim_conformance DISCOVERY_MODE PRE_TEST)
endif()
