find_package(GTest REQUIRED)
include(GoogleTest)

# Counting global operator new/delete, linked into every test executable that
# proves "no heap in the cycle" (DEVELOPERS.md convention 3).
add_library(lwrctl_test_alloc STATIC common/alloc_counter.cpp)
target_include_directories(lwrctl_test_alloc PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
lwrctl_warnings(lwrctl_test_alloc)

# One folder per area; each owns its CMakeLists.txt.
foreach(area model firmware sim)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
