# SocketCAN port (issue 10): lwrctl::hal::can::SocketCanPort on a Linux CAN_RAW socket.
# Host-only target, the only code of the project that includes Linux CAN headers; the
# hal core never depends on it. Built with the embedded rules (no exceptions, no RTTI):
# the same code is meant to run on a Linux control board.
add_library(lwrctl_hal_socketcan STATIC src/socketcan_port.cpp src/can_netlink.cpp)
target_include_directories(lwrctl_hal_socketcan PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lwrctl_hal_socketcan PUBLIC lwrctl_hal)
lwrctl_embedded(lwrctl_hal_socketcan)
