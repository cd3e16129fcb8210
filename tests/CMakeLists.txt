find_package(GTest REQUIRED)
include(GoogleTest)

# Shared test support: the model plant, the controller rig, the case names of typed
# suites, the allocation counter (lwrctl_test_alloc) and a main for typed suites.
add_subdirectory(support)

# One folder per area; each owns its CMakeLists.txt.
foreach(area model firmware step sim hal emulated vcan boards replay)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
