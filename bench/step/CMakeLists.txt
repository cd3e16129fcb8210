# Control-cycle benchmark (docs/performance.md, "Control cycle"): the firmware step() of
# the three paper cases against an independent reference implementation of the same law
# (reference/: Orocos KDL + dynamically sized Eigen, the way a typical ROS user writes it),
# the Google Benchmark side by side, and the callgrind driver. The equality test of the
# two is tests/step (lwrctl_tests_step_reference).
find_package(orocos_kdl REQUIRED)
include(CheckCXXCompilerFlag)

# valgrind 3.19 stops with SIGILL on AVX-512 instructions: the binaries that callgrind runs
# (and the reference library they link) never use them, even if the build adds -march=native.
check_cxx_compiler_flag(-mno-avx512f LWRCTL_STEP_HAVE_MNO_AVX512F)
function(lwrctl_step_no_avx512 target)
  if(LWRCTL_STEP_HAVE_MNO_AVX512F)
    target_compile_options(${target} PRIVATE -mno-avx512f)
  endif()
endfunction()

# Reference implementation: host library, no dependency on firmware/ or the model; it reads
# the parameter file with lwrctl_model_file (model/file/).
add_library(lwrctl_reference STATIC reference/src/robot.cpp reference/src/controller.cpp)
target_include_directories(lwrctl_reference PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/reference/include)
target_include_directories(lwrctl_reference SYSTEM PUBLIC ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(lwrctl_reference PUBLIC Eigen3::Eigen ${orocos_kdl_LIBRARIES}
                                       PRIVATE lwrctl_model_file)
target_compile_features(lwrctl_reference PUBLIC cxx_std_20)
lwrctl_warnings(lwrctl_reference)
lwrctl_step_no_avx512(lwrctl_reference)

# Shared set-up of the test (tests/step), the benchmark and the driver (step_cases.hpp);
# the closed-loop states come from the model plant of tests/support.
add_library(lwrctl_step_cases INTERFACE)
target_include_directories(lwrctl_step_cases INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}
                                                      ${PROJECT_SOURCE_DIR}/firmware/boards/common/include)
target_link_libraries(lwrctl_step_cases INTERFACE lwrctl_firmware lwrctl_reference
                                                  lwrctl_test_support lwrctl_model_file)

# Google Benchmark: firmware step() and the reference, per case, on the same 1000 states.
add_executable(lwrctl_bench_step bench_step.cpp)
target_link_libraries(lwrctl_bench_step PRIVATE lwrctl_step_cases benchmark::benchmark)
lwrctl_warnings(lwrctl_bench_step)

# Callgrind driver (bench/step/callgrind.sh).
add_executable(lwrctl_step_callgrind step_callgrind.cpp)
target_link_libraries(lwrctl_step_callgrind PRIVATE lwrctl_step_cases)
lwrctl_warnings(lwrctl_step_callgrind)
lwrctl_step_no_avx512(lwrctl_step_callgrind)

# Outputs of step() on fixed states, to compare two builds (scripts/bench, issue 23).
add_executable(lwrctl_step_outputs step_outputs.cpp)
target_link_libraries(lwrctl_step_outputs PRIVATE lwrctl_step_cases)
lwrctl_warnings(lwrctl_step_outputs)
