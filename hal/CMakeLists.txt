# The hardware abstraction (CANopen CiA 301/402 over SocketCAN, in-process bus)
# arrives with the HAL issue; nothing is built here yet.
