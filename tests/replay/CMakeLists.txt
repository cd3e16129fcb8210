if(NOT TARGET lwrctl-sim)
  return()
endif()
# Issue 22: the run's replay.html in a real browser and its run.mcap read back by an
# independent reader. Both need the npm packages of sim_host/replay (scripts/deps runs
# npm ci there) and, for the browser, Debian's chromium; where one cannot be installed
# the test reports "Skipped" with the reason (exit 77).
add_executable(lwrctl_tests_replay_mcap_writer mcap_writer_test.cpp)
target_link_libraries(lwrctl_tests_replay_mcap_writer PRIVATE lwrctl_sim GTest::gtest_main)
target_include_directories(lwrctl_tests_replay_mcap_writer PRIVATE ${PROJECT_SOURCE_DIR}/sim_host/src)
lwrctl_warnings(lwrctl_tests_replay_mcap_writer)
gtest_discover_tests(lwrctl_tests_replay_mcap_writer DISCOVERY_MODE PRE_TEST)

set(replay_out ${CMAKE_CURRENT_BINARY_DIR}/out)
set(replay_node_modules ${PROJECT_SOURCE_DIR}/sim_host/replay/node_modules)
find_program(LWRCTL_NODE NAMES node nodejs)

# The runs the tests look at: Case I of the demo (pushes), with --mcap, and the collision
# study's traced impact on link 4 (an impactor, the pipeline's named link).
add_test(NAME replay.demo_run
         COMMAND lwrctl-sim demo --cases case1 --transport direct --no-plots --mcap --out ${replay_out}/demo)
set_tests_properties(replay.demo_run PROPERTIES FIXTURES_SETUP replay_demo TIMEOUT 300)
add_test(NAME replay.impact_run
         COMMAND lwrctl-sim collisions --trace ${PROJECT_SOURCE_DIR}/sim_host/scenarios/impact_link4.json
                 --out ${replay_out}/impact)
set_tests_properties(replay.impact_run PROPERTIES FIXTURES_SETUP replay_impact TIMEOUT 120)

function(replay_node_test name fixture)
  if(NOT LWRCTL_NODE)
    add_test(NAME ${name} COMMAND sh -c "echo 'SKIPPED: no node (Debian nodejs; scripts/deps test installs it)'; exit 77")
  elseif(NOT LWRCTL_HAVE_REPLAY_VIEWER)
    add_test(NAME ${name} COMMAND sh -c "echo 'SKIPPED: no npm packages in sim_host/replay/node_modules at configure time (scripts/deps test runs npm ci)'; exit 77")
  else()
    add_test(NAME ${name} COMMAND ${LWRCTL_NODE} ${ARGN})
  endif()
  set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED ${fixture} SKIP_RETURN_CODE 77 TIMEOUT 180
                       ENVIRONMENT "NODE_PATH=${replay_node_modules}")
endfunction()

# The screenshot of the README (docs/figures/replay.png) is this test's replay-case1.png.
replay_node_test(replay.browser_demo replay_demo ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.cjs
                 ${replay_out}/demo/case1_obs/replay.html --screenshot ${replay_out}/replay-case1.png --at 12)
replay_node_test(replay.browser_impact replay_impact ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.cjs
                 ${replay_out}/impact/replay.html --screenshot ${replay_out}/replay-impact.png --at 0.425)
replay_node_test(replay.mcap_readback replay_demo ${CMAKE_CURRENT_SOURCE_DIR}/mcap_test.cjs
                 ${replay_out}/demo/case1_obs)

# The two-process plant's replay (lwrctl-sim plant in the vcan VM): the Case I run of
# vcan.two_process (tests/vcan), after it; skipped when that test did not run or write it.
replay_node_test(replay.browser_plant replay_demo ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.cjs
                 ${CMAKE_BINARY_DIR}/tests/vcan/vm/two_process/case1/plant/replay.html
                 --skip-if-missing "the plant replay comes from vcan.two_process, run it first")
# (DEPENDS only orders: without vcan.two_process in the run this test reads an older
# output or skips.)
set_tests_properties(replay.browser_plant PROPERTIES DEPENDS vcan.two_process)
