# Python bindings benchmark (issue 21, docs/performance.md "Python bindings"): the C++ side
# of bench/python/bench.py, the same Case II step() and model calls timed in C++.
add_executable(lwrctl_py_bench_cpp bench_cpp.cpp)
target_link_libraries(lwrctl_py_bench_cpp PRIVATE lwrctl_firmware lwrctl_model benchmark::benchmark)
lwrctl_warnings(lwrctl_py_bench_cpp)
