# Shared test support (issue 7), linked by the tests and the benchmarks:
#  - lwrctl_test_support (headers): the model as an RK4 plant (model_plant.hpp), the
#    controller-on-plant rig of the firmware tests (controller_rig.hpp, needs GoogleTest)
#    and the names of the paper cases for typed suites (stack_names.hpp).
#  - lwrctl_test_alloc: the process-wide allocation counter (alloc_counter.hpp). Linking
#    it replaces the process's allocator entry points, so only the zero-heap tests link it.
#  - lwrctl_test_main: main() for test executables with typed suites, in place of
#    GTest::gtest_main (short ctest names, see test_main.cpp).
add_library(lwrctl_test_support INTERFACE)
target_include_directories(lwrctl_test_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lwrctl_test_support INTERFACE lwrctl_firmware lwrctl_model)

add_library(lwrctl_test_alloc STATIC alloc_counter.cpp)
target_include_directories(lwrctl_test_alloc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
lwrctl_warnings(lwrctl_test_alloc)

add_library(lwrctl_test_main STATIC test_main.cpp)
target_link_libraries(lwrctl_test_main PUBLIC GTest::gtest)
lwrctl_warnings(lwrctl_test_main)
