# hal core tests (issue 9): CAN frame, in-process bus, candump format, CiA 301 codecs
# and state machines, CiA 402 state machine (exhaustive), the JointDrives facade, the
# bounded fuzz (separate executable) and the zero-heap proof (separate executable: it
# links the allocation counter, which replaces the process's allocator).
# UBSan's vptr check (host-asan preset: -fsanitize=undefined) needs the typeinfo of
# every polymorphic class it sees; lwrctl_hal is built with -fno-rtti (embedded), so the
# test code must not instrument calls through the hal's virtual classes.
set(LWRCTL_HAL_TEST_FLAGS -fno-sanitize=vptr)

add_executable(lwrctl_tests_hal
  test_can.cpp
  test_inproc_bus.cpp
  test_candump.cpp
  test_nmt_sync.cpp
  test_sdo.cpp
  test_pdo_emcy.cpp
  test_cia402.cpp
  test_joint_drives.cpp
)
target_link_libraries(lwrctl_tests_hal PRIVATE lwrctl_hal lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_hal)
target_compile_options(lwrctl_tests_hal PRIVATE ${LWRCTL_HAL_TEST_FLAGS})
gtest_discover_tests(lwrctl_tests_hal DISCOVERY_MODE PRE_TEST)

# The bounded fuzz (decoders, candump parser, bus counters, the JointDrives facade in
# every lifecycle state): its own executable, so that the sanitizer preset can build and
# run just it (cmake --build --preset host-asan --target lwrctl_tests_hal_fuzz).
add_executable(lwrctl_tests_hal_fuzz test_fuzz.cpp)
target_link_libraries(lwrctl_tests_hal_fuzz PRIVATE lwrctl_hal lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_hal_fuzz)
target_compile_options(lwrctl_tests_hal_fuzz PRIVATE ${LWRCTL_HAL_TEST_FLAGS})
gtest_discover_tests(lwrctl_tests_hal_fuzz DISCOVERY_MODE PRE_TEST)

add_executable(lwrctl_tests_hal_alloc test_hal_alloc.cpp)
target_link_libraries(lwrctl_tests_hal_alloc PRIVATE lwrctl_hal lwrctl_test_alloc lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_hal_alloc)
target_compile_options(lwrctl_tests_hal_alloc PRIVATE ${LWRCTL_HAL_TEST_FLAGS})
gtest_discover_tests(lwrctl_tests_hal_alloc DISCOVERY_MODE PRE_TEST)
