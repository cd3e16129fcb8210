# Loop timing on the host (issue 11, docs/performance.md "Loop timing"): the firmware's
# 1 kHz cycle on an absolute-deadline loop; plot_loop_timing.py draws the histograms.
add_executable(lwrctl_loop_timing loop_timing.cpp)
target_include_directories(lwrctl_loop_timing PRIVATE ${PROJECT_SOURCE_DIR}/firmware/boards/common/include)
target_link_libraries(lwrctl_loop_timing PRIVATE lwrctl_firmware lwrctl_test_support)
lwrctl_warnings(lwrctl_loop_timing)

# Heap allocations per cycle, firmware and reference (the one table of scripts/bench).
add_executable(lwrctl_heap_per_cycle heap_per_cycle.cpp)
target_link_libraries(lwrctl_heap_per_cycle PRIVATE lwrctl_step_cases lwrctl_test_alloc)
lwrctl_warnings(lwrctl_heap_per_cycle)
