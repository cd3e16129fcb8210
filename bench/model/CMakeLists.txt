# Model benchmarks (docs/performance.md, "Model"): generated code vs Orocos KDL, the
# callgrind driver, and the model report for scripts/demo.

# Short table of the model checks against KDL (scripts/demo).
add_executable(lwrctl_model_report model_report.cpp)
target_link_libraries(lwrctl_model_report PRIVATE lwrctl_model_kdlref)
lwrctl_warnings(lwrctl_model_report)

# Generated model vs KDL, side by side, with the ratio table.
add_executable(lwrctl_bench_model bench_model.cpp)
target_link_libraries(lwrctl_bench_model PRIVATE lwrctl_model_kdlref lwrctl_model_gen benchmark::benchmark)
lwrctl_warnings(lwrctl_bench_model)

# Callgrind driver (bench/model/callgrind.sh). valgrind 3.19 stops with SIGILL on AVX-512,
# so never build it with AVX-512 even if the build adds -march=native.
add_executable(lwrctl_model_callgrind model_callgrind.cpp)
target_link_libraries(lwrctl_model_callgrind PRIVATE lwrctl_model lwrctl_model_gen lwrctl_model_kdlref)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-mno-avx512f LWRCTL_HAVE_MNO_AVX512F)
if(LWRCTL_HAVE_MNO_AVX512F)
  target_compile_options(lwrctl_model_callgrind PRIVATE -mno-avx512f)
endif()
lwrctl_warnings(lwrctl_model_callgrind)
