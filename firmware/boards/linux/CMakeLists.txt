# The Linux control board (issue 20): the controller's Linux program with no simulation
# in it. lwrctl_board_linux: the arm's bus data, the cycle loop with the port, the clock
# and the controller injected (loop.hpp), the Linux side (program.hpp: options, kernel
# check, mlockall/SCHED_FIFO, SocketCAN, outputs); sim_host's lwrctl-ctrl and plant side
# use it too. lwrctl-board: the board program. Built on the host and in the aarch64-linux
# cross build; links model, firmware, hal and the SocketCAN port only (tests/boards:
# boards.linux_program_links_no_simulation checks the binary).
# Linux program code, not embedded: exceptions for bad options, nlohmann-json for the
# summary (header-only; the cross build finds it like Eigen).
find_package(nlohmann_json 3 REQUIRED)

add_library(lwrctl_board_linux STATIC src/arm_bus.cpp src/loop.cpp src/program.cpp src/config_file.cpp
                                      src/bitrates.cpp)
target_include_directories(lwrctl_board_linux PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lwrctl_board_linux PUBLIC lwrctl_hal lwrctl_hal_socketcan lwrctl_model
                                               nlohmann_json::nlohmann_json)
lwrctl_warnings(lwrctl_board_linux)
# lwrctl_hal has no RTTI: UBSan's vptr check (host-asan) must not instrument calls through
# its virtual classes (can::Port), as in tests/hal/CMakeLists.txt.
target_compile_options(lwrctl_board_linux PRIVATE -fno-sanitize=vptr)

add_executable(lwrctl-board main.cpp)
target_include_directories(lwrctl-board PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(lwrctl-board PRIVATE lwrctl_board_linux lwrctl_firmware)
lwrctl_warnings(lwrctl-board)
target_compile_options(lwrctl-board PRIVATE -fno-sanitize=vptr)
