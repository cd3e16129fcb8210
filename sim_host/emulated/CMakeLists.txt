# Strict emulated CANopen nodes (issue 9 §4): CiA 402 joint drives and a force sensor on
# lwrctl::hal CAN ports, bridged to an abstract plant (plant_io.hpp); bus budget (§3).
# Host library: heap at set-up only. Dictionary and formulas: docs/hal.md.
add_library(lwrctl_emulated STATIC
  src/eds.cpp
  src/node.cpp
  src/drive.cpp
  src/ft_sensor.cpp
  src/bus_budget.cpp
  src/bus_server.cpp
)
# The committed EDS files the nodes build their dictionaries from unless told another
# (DriveConfig::eds, SensorConfig::eds).
target_compile_definitions(lwrctl_emulated PRIVATE
  LWRCTL_EDS_DIR="${PROJECT_SOURCE_DIR}/firmware/boards/linux/config")
target_include_directories(lwrctl_emulated PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(lwrctl_emulated PUBLIC cxx_std_20)
target_link_libraries(lwrctl_emulated PUBLIC lwrctl_hal)
lwrctl_warnings(lwrctl_emulated)
# lwrctl_hal has no RTTI: UBSan's vptr check (host-asan) must not instrument calls
# through its virtual classes (can::Port), as in tests/hal/CMakeLists.txt.
target_compile_options(lwrctl_emulated PRIVATE -fno-sanitize=vptr)
