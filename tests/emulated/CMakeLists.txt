# Emulated drives + sensor against the hal's JointDrives facade on the in-process bus,
# the SDO server's abort codes, the bus budget, docs/hal.md against the dictionaries;
# the bounded fuzz of the nodes (separate executable).
# lwrctl_hal is built without RTTI: no UBSan vptr checks on its virtual classes.
if(NOT TARGET lwrctl_emulated)  # sim_host/emulated is host only
  return()
endif()
add_executable(lwrctl_tests_emulated
  test_emulated_drives.cpp
  test_bus_budget.cpp
  test_conformance.cpp
  test_eds.cpp
)
target_link_libraries(lwrctl_tests_emulated PRIVATE lwrctl_emulated lwrctl_test_main)
target_compile_definitions(lwrctl_tests_emulated PRIVATE LWRCTL_HAL_DOC="${PROJECT_SOURCE_DIR}/docs/hal.md"
  LWRCTL_EDS_DIR="${PROJECT_SOURCE_DIR}/firmware/boards/linux/config")
lwrctl_warnings(lwrctl_tests_emulated)
target_compile_options(lwrctl_tests_emulated PRIVATE -fno-sanitize=vptr)
gtest_discover_tests(lwrctl_tests_emulated DISCOVERY_MODE PRE_TEST)

# Bounded fuzz of the nodes' SDO server, NMT, SYNC and PDO handling: its own executable,
# so that the sanitizer preset can build and run just it
# (cmake --build --preset host-asan --target lwrctl_tests_emulated_fuzz).
add_executable(lwrctl_tests_emulated_fuzz test_sdo_server_fuzz.cpp)
target_link_libraries(lwrctl_tests_emulated_fuzz PRIVATE lwrctl_emulated lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_emulated_fuzz)
target_compile_options(lwrctl_tests_emulated_fuzz PRIVATE -fno-sanitize=vptr)
gtest_discover_tests(lwrctl_tests_emulated_fuzz DISCOVERY_MODE PRE_TEST)

# Zero heap per cycle (links the process-wide allocation counter, so its own executable).
add_executable(lwrctl_tests_emulated_alloc test_emulated_alloc.cpp)
target_link_libraries(lwrctl_tests_emulated_alloc PRIVATE lwrctl_emulated lwrctl_test_alloc lwrctl_test_main)
lwrctl_warnings(lwrctl_tests_emulated_alloc)
target_compile_options(lwrctl_tests_emulated_alloc PRIVATE -fno-sanitize=vptr)
gtest_discover_tests(lwrctl_tests_emulated_alloc DISCOVERY_MODE PRE_TEST)
