# The simulator (host only; docs/architecture.md): src/ has one folder per part, each
# depending only on those above it in this list:
#   plant/     the Bullet plant, the robot description, the ground truth of a run
#   scenario/  scenario files
#   bus/       the arm's CANopen bus: emulated nodes in process and over SocketCAN
#   report/    summaries, tables and statistics of runs
#   record/    replay.html and run.mcap
#   runs/      the closed loop, the controller set-up of a scenario, runs and demos
#   studies/   the randomized collision and robustness studies
#   programs/  lwrctl-sim's command line and lwrctl-ctrl
find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET64 REQUIRED IMPORTED_TARGET bullet-float64)
find_package(nlohmann_json 3 REQUIRED)

add_library(lwrctl_sim STATIC
  src/plant/description.cpp
  src/plant/plant.cpp
  src/scenario/scenario.cpp
)
target_include_directories(lwrctl_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                      PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# Imported targets: their headers are SYSTEM, so Bullet's warnings stay out of -Werror.
target_link_libraries(lwrctl_sim PUBLIC Eigen3::Eigen PkgConfig::BULLET64 nlohmann_json::nlohmann_json)
target_link_libraries(lwrctl_sim PRIVATE lwrctl_model_file)  # description.cpp reads lwr4.json
# The runner finds model/lwr4.json, the scenarios and the plot script in the source tree.
target_compile_definitions(lwrctl_sim PUBLIC LWRCTL_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/..")
lwrctl_warnings(lwrctl_sim)

# The closed loop needs the controller (firmware/) and the model.
if(TARGET lwrctl_firmware)
  target_sources(lwrctl_sim PRIVATE src/plant/ground_truth.cpp
                                    src/bus/arm_bus.cpp src/bus/canopen_bus.cpp
                                    src/report/output.cpp src/report/statistics.cpp
                                    src/runs/closed_loop.cpp src/runs/setup.cpp src/runs/runner.cpp
                                    src/studies/collision_study.cpp src/studies/detection_bound.cpp
                                    src/studies/robustness_study.cpp
                                    src/programs/cli.cpp)
  # The canopen transport: the hal facade and the emulated nodes on an in-process bus.
  target_link_libraries(lwrctl_sim PUBLIC lwrctl_firmware lwrctl_model lwrctl_emulated)
  # The arm's bus data, the facade's configuration and messages, the end of a run, the
  # cycle loop of lwrctl-ctrl: the board library (firmware/boards/linux), shared with the
  # board program lwrctl-board.
  target_link_libraries(lwrctl_sim PUBLIC lwrctl_board_linux)
  # lwrctl_hal has no RTTI (see sim_host/emulated/CMakeLists.txt).
  set_source_files_properties(src/bus/canopen_bus.cpp src/bus/arm_bus.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=vptr)
  # The two-process loop over SocketCAN (issue 10): the plant side (lwrctl-sim plant) and
  # lwrctl-ctrl, the board program's loop (lwrctl_board_linux) with the controller of a
  # simulation scenario.
  if(TARGET lwrctl_hal_socketcan)
    target_sources(lwrctl_sim PRIVATE src/bus/socketcan_nodes.cpp src/bus/socketcan_plant.cpp)
    target_link_libraries(lwrctl_sim PUBLIC lwrctl_hal_socketcan)
    target_compile_definitions(lwrctl_sim PUBLIC LWRCTL_HAVE_SOCKETCAN=1)
    set_source_files_properties(src/bus/socketcan_nodes.cpp src/bus/socketcan_plant.cpp PROPERTIES COMPILE_OPTIONS
                                -fno-sanitize=vptr)
    add_executable(lwrctl-ctrl src/programs/ctrl_main.cpp)
    target_link_libraries(lwrctl-ctrl PRIVATE lwrctl_sim)
    target_include_directories(lwrctl-ctrl PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
    lwrctl_warnings(lwrctl-ctrl)
    set_source_files_properties(src/programs/ctrl_main.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=vptr)
  endif()
  # replay.html and run.mcap of a run (issue 22).
  add_subdirectory(replay)
  add_executable(lwrctl-sim src/programs/main.cpp)
  target_link_libraries(lwrctl-sim PRIVATE lwrctl_sim)
  lwrctl_warnings(lwrctl-sim)
endif()

# Emulated CANopen drives and sensor node (issue 9 §4), host only.
add_subdirectory(emulated)
