find_package(benchmark REQUIRED)
# One folder per area; each owns its CMakeLists.txt.
foreach(area model step hal timing python)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
