# pytest suites of the bindings (issue 21), run by ctest (label python). They need
# Debian's python3-pytest; without it they are not added (scripts/deps test installs it).
execute_process(COMMAND ${Python_EXECUTABLE} -c "import pytest, numpy" RESULT_VARIABLE LWRCTL_PYTEST_MISSING
                OUTPUT_QUIET ERROR_QUIET)
if(LWRCTL_PYTEST_MISSING)
  message(STATUS "lwrctl: python3-pytest or python3-numpy missing, Python tests skipped")
  return()
endif()

# The C++ side of the comparisons (reference.cpp).
add_executable(lwrctl_py_reference reference.cpp)
target_link_libraries(lwrctl_py_reference PRIVATE lwrctl_firmware lwrctl_model)
lwrctl_warnings(lwrctl_py_reference)

foreach(suite model controller sim can errors stubs install examples)
  add_test(NAME python.${suite}
           COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_${suite}.py)
  set_tests_properties(python.${suite} PROPERTIES
    LABELS python
    ENVIRONMENT "PYTHONPATH=${LWRCTL_PY_DIR};LWRCTL_PY_REFERENCE=$<TARGET_FILE:lwrctl_py_reference>;LWRCTL_SIM=$<TARGET_FILE:lwrctl-sim>;LWRCTL_SOURCE_DIR=${PROJECT_SOURCE_DIR};LWRCTL_BUILD_DIR=${CMAKE_BINARY_DIR};PYTHONDONTWRITEBYTECODE=1")
endforeach()
set_tests_properties(python.install PROPERTIES RESOURCE_LOCK python_install)
