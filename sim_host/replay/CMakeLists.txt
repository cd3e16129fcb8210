# replay.html (issue 22): the viewer (viewer.js, three.js and its OrbitControls from
# node_modules) bundled by esbuild into one script at build time; the runner inlines it
# with the run's data into replay.html.in. The npm packages come from the lock file
# (scripts/deps: npm ci in this folder). Without them lwrctl-sim writes no replay.html
# and says why.
target_sources(lwrctl_sim PRIVATE ../src/record/replay.cpp ../src/record/replay_mcap.cpp ../src/record/mcap_writer.cpp)

set(LWRCTL_REPLAY_ESBUILD ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/.bin/esbuild)
set(LWRCTL_REPLAY_BUNDLE ${CMAKE_CURRENT_BINARY_DIR}/viewer.bundle.js)
if(EXISTS ${LWRCTL_REPLAY_ESBUILD} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/node_modules/three/package.json)
  add_custom_command(
    OUTPUT ${LWRCTL_REPLAY_BUNDLE}
    COMMAND ${LWRCTL_REPLAY_ESBUILD} ${CMAKE_CURRENT_SOURCE_DIR}/viewer.js --bundle --minify
            --format=iife --target=es2020 --log-level=warning --outfile=${LWRCTL_REPLAY_BUNDLE}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/viewer.js ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    COMMENT "replay: bundling three.js and the viewer (esbuild)")
  add_custom_target(lwrctl_replay_viewer DEPENDS ${LWRCTL_REPLAY_BUNDLE})
  add_dependencies(lwrctl_sim lwrctl_replay_viewer)
  target_compile_definitions(lwrctl_sim PRIVATE LWRCTL_REPLAY_BUNDLE="${LWRCTL_REPLAY_BUNDLE}")
  set(LWRCTL_HAVE_REPLAY_VIEWER ON CACHE INTERNAL "replay viewer bundled")
else()
  message(STATUS "replay: no npm packages in ${CMAKE_CURRENT_SOURCE_DIR}/node_modules "
                 "(scripts/deps demo runs npm ci): lwrctl-sim writes no replay.html")
  set(LWRCTL_HAVE_REPLAY_VIEWER OFF CACHE INTERNAL "replay viewer bundled")
endif()
