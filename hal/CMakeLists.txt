# Hardware abstraction core (issue 9): CAN frame and port seam, in-process bus with
# fault injection and candump log format, CANopen CiA 301 (NMT, heartbeat, SYNC,
# expedited SDO, PDO, EMCY) and CiA 402 (drive state machine, objects). Embedded code:
# fixed size, no heap, no exceptions/RTTI, no clocks, no I/O; built for the board too.
# Platform ports live in hal/ports/ and are separate targets (SocketCAN: host builds).
add_library(lwrctl_hal STATIC
  src/status.cpp
  src/can/frame.cpp
  src/can/inproc_bus.cpp
  src/can/candump.cpp
  src/cia301/nmt.cpp
  src/cia301/sync.cpp
  src/cia301/sdo.cpp
  src/cia301/pdo.cpp
  src/cia301/emcy.cpp
  src/cia402/state_machine.cpp
  src/cia402/objects.cpp
  src/joint_drives.cpp
)
target_include_directories(lwrctl_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(lwrctl_hal PUBLIC cxx_std_20)
lwrctl_embedded(lwrctl_hal)

# Linux's CAN headers stay out of the core: the SocketCAN port is its own target.
if(LWRCTL_HOST)
  add_subdirectory(ports/socketcan)
endif()
