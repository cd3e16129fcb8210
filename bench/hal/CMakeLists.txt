# HAL per-cycle benchmark (docs/performance.md, "HAL per cycle"): the JointDrives facade's
# read() and write() of one control cycle, and read + Controller<CaseIII>::step() + write
# beside step() alone, on frames recorded from the emulated drives and sensor
# (sim_host/emulated) and replayed into the master's port (hal_replay.hpp); the Google
# Benchmark and the callgrind driver (callgrind.sh). The closed-loop states and the
# controller configuration come from bench/step (lwrctl_step_cases).
add_library(lwrctl_hal_replay INTERFACE)
target_include_directories(lwrctl_hal_replay INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lwrctl_hal_replay INTERFACE lwrctl_step_cases lwrctl_emulated)

# lwrctl_hal has no RTTI: no UBSan vptr checks (host-asan) on calls through its virtual
# classes, as in tests/hal/CMakeLists.txt.
add_executable(lwrctl_bench_hal bench_hal.cpp)
target_link_libraries(lwrctl_bench_hal PRIVATE lwrctl_hal_replay benchmark::benchmark)
lwrctl_warnings(lwrctl_bench_hal)
target_compile_options(lwrctl_bench_hal PRIVATE -fno-sanitize=vptr)

# Callgrind driver (bench/hal/callgrind.sh); -mno-avx512f as for bench/step's driver.
add_executable(lwrctl_hal_callgrind hal_callgrind.cpp)
target_link_libraries(lwrctl_hal_callgrind PRIVATE lwrctl_hal_replay)
lwrctl_warnings(lwrctl_hal_callgrind)
target_compile_options(lwrctl_hal_callgrind PRIVATE -fno-sanitize=vptr)
lwrctl_step_no_avx512(lwrctl_hal_callgrind)
