# SocketCAN port (issue 10).
#  - lwrctl_tests_socketcan_unit: the port without a bus (error-frame decoding, errno
#    mapping, closed port) and the rtnetlink messages of the bit rates (can_netlink.hpp:
#    encoding and the reply parser, test_can_netlink.cpp); runs on any host.
#  - lwrctl_tests_vcan: the port on vcan0/vcan1 with can-utils as the peer. The build
#    machines' kernels have no CAN, so ctest runs it inside a QEMU VM (run-in-vm.sh,
#    label vcan), SKIPPED (77) with the reason when QEMU or the kernel is not installed.
# lwrctl_hal is built without RTTI: no UBSan vptr checks on its virtual classes.
if(NOT TARGET lwrctl_hal_socketcan)
  return()
endif()
find_package(Threads REQUIRED)

add_executable(lwrctl_tests_socketcan_unit test_socketcan_unit.cpp test_can_netlink.cpp)
target_link_libraries(lwrctl_tests_socketcan_unit PRIVATE lwrctl_hal_socketcan lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_socketcan_unit)
target_compile_options(lwrctl_tests_socketcan_unit PRIVATE -fno-sanitize=vptr)
gtest_discover_tests(lwrctl_tests_socketcan_unit DISCOVERY_MODE PRE_TEST)

# Links the allocation counter (one test proves send/poll heap-free); counting does not
# change what the other tests see.
add_executable(lwrctl_tests_vcan test_socketcan.cpp)
target_link_libraries(lwrctl_tests_vcan PRIVATE lwrctl_hal_socketcan lwrctl_test_alloc lwrctl_test_main
                                                Threads::Threads)
lwrctl_warnings(lwrctl_tests_vcan)
target_compile_options(lwrctl_tests_vcan PRIVATE -fno-sanitize=vptr)

# One VM boot for the whole binary (a boot costs ~6 s of emulation; one per test case
# would be most of the label's time). The image is built once into the build directory.
set(LWRCTL_VCAN_IMAGE ${CMAKE_BINARY_DIR}/vcan-vm)
set(vm_out ${CMAKE_CURRENT_BINARY_DIR}/vm)
add_test(NAME vcan.socketcan
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-in-vm.sh --image ${LWRCTL_VCAN_IMAGE}
                 --out ${vm_out}/socketcan --timeout 240
                 -- $<TARGET_FILE:lwrctl_tests_vcan> --gtest_output=xml:${vm_out}/socketcan/gtest.xml)
# The harness itself: the guest's exit status (3, after checking the buses it promises)
# must come back as such, or a failing test binary could pass.
add_test(NAME vcan.harness_reports_guest_status
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run-in-vm.sh --image ${LWRCTL_VCAN_IMAGE}
                 --out ${vm_out}/harness --timeout 120 --expect-rc 3
                 -- /bin/sh -c "test $(cat /sys/class/net/vcan0/mtu) = 72 && test -d /sys/class/net/vcan1 && grep -q '^can ' /proc/modules && exit 3")
set_tests_properties(vcan.socketcan vcan.harness_reports_guest_status PROPERTIES
                     LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 300)
# And without QEMU it must say SKIPPED with the reason (exit 77), not pass or fail.
add_test(NAME vcan.harness_skips_without_qemu
         COMMAND ${CMAKE_COMMAND} -E env LWRCTL_VM_QEMU=/nonexistent/qemu-system-x86_64
                 ${CMAKE_CURRENT_SOURCE_DIR}/run-in-vm.sh --image ${LWRCTL_VCAN_IMAGE}
                 --out ${vm_out}/skip -- /bin/true)
set_tests_properties(vcan.harness_skips_without_qemu PROPERTIES LABELS vcan
                     PASS_REGULAR_EXPRESSION "^SKIPPED: qemu-system-x86_64 not found")

# The two-process closed loop (issue 10): lwrctl-ctrl and lwrctl-sim plant over vcan0 +
# vcan2 in one VM boot (a lifecycle run under candump with injected frames, a SIGINT, the
# shortened Cases I-III), checked against the in-process canopen run
# (tests/vcan/two-process.sh, check_two_process.py; docs/vcan.md). About 3 minutes.
if(TARGET lwrctl-ctrl AND TARGET lwrctl-sim AND TARGET lwrctl-board)
  add_test(NAME vcan.two_process
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/two-process.sh ${CMAKE_BINARY_DIR} ${vm_out}/two_process)
  # Not serial: it waits for each cycle's feedback, so a busy host slows it but does not
  # change its result (measured at load 5 on the 2 cores); in parallel it overlaps the
  # cross builds of the boards tests.
  set_tests_properties(vcan.two_process PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()

# The drive data from the bus file (issue 20 item 2): lwrctl-ctrl and lwrctl-sim plant with
# the committed bus file (their default) and with a copy in which joint 4 has another
# node-ID, encoder resolution and bus; joint 4's frames must move, the rows must not
# (tests/vcan/bus-file.sh, check_bus_file.py; docs/vcan.md). About 3 minutes.
if(TARGET lwrctl-ctrl AND TARGET lwrctl-sim)
  add_test(NAME vcan.bus_file_moves_drive
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bus-file.sh ${CMAKE_BINARY_DIR} ${vm_out}/bus_file)
  set_tests_properties(vcan.bus_file_moves_drive PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 900)
  # The same programs with a bad bus file, on the host (no CAN needed: the file is read
  # before any interface is opened).
  add_test(NAME boards.ctrl_and_plant_bad_bus_file_exit_3
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_bad_bus_file.sh $<TARGET_FILE:lwrctl-ctrl>
                   $<TARGET_FILE:lwrctl-sim> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/bad_bus_file)
endif()

# The cross-built aarch64 board program against the plant (issue 20 item 3): lwrctl-board
# of the aarch64-linux toolchain under qemu-aarch64-static in the VM (with an LD_PRELOAD
# library for the CAN socket options qemu-user does not translate: tests/vcan/qemu-user/)
# and the host's x86-64 lwrctl-board, each against lwrctl-sim plant over the bus file's
# can0 + can1, from the committed configuration files; the plant's rows of the two runs
# compared (tests/vcan/board-aarch64.sh, check_board_aarch64.py; docs/vcan.md). Builds the
# aarch64 program in the cross build dir of the boards tests (shared under a lock).
if(TARGET lwrctl-sim AND TARGET lwrctl-board)
  add_test(NAME vcan.board_aarch64_matches_x86
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/board-aarch64.sh ${CMAKE_BINARY_DIR} ${vm_out}/board_aarch64)
  set_tests_properties(vcan.board_aarch64_matches_x86 PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 2400)
endif()

# The bus file's bit rates on the VM's vcan buses (issue 20 item 2): lwrctl-board reads the
# interfaces back over rtnetlink before it opens them; vcan has no bit timing, so it says
# so on one line per interface, with and without --set-bitrates, and its communication
# test against lwrctl-sim plant goes on to its verdict; a non-CAN interface (lo) is exit 7
# (tests/vcan/bitrates.sh, check_bitrates.sh; docs/boards.md "Bus file"). About 1 minute.
if(TARGET lwrctl-sim AND TARGET lwrctl-board)
  add_test(NAME vcan.board_bitrates_on_vcan
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bitrates.sh ${CMAKE_BINARY_DIR} ${vm_out}/bitrates)
  set_tests_properties(vcan.board_bitrates_on_vcan PROPERTIES LABELS vcan SKIP_RETURN_CODE 77 TIMEOUT 900)
endif()
