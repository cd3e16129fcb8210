# Python bindings (issue 21): the extension lwrctl._lwrctl (pybind11, Debian's pybind11-dev
# and /usr/bin/python3) and the pure-Python package around it (python/lwrctl/). A thin
# layer: values are copied in and out as numpy arrays; every computation is the C++ one.
# The package is assembled in ${CMAKE_BINARY_DIR}/python (PYTHONPATH for the build tree)
# and installed into <prefix>/lib/python3/dist-packages by `cmake --install`.
if(NOT EXISTS /usr/bin/python3)
  message(STATUS "lwrctl: no /usr/bin/python3, Python bindings skipped")
  return()
endif()
set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the bindings are built for (Debian's)")
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 2.10 CONFIG QUIET)
if(NOT pybind11_FOUND OR NOT Python_FOUND)
  message(STATUS "lwrctl: pybind11-dev or python3-dev missing (scripts/deps test), Python bindings skipped")
  return()
endif()

set(LWRCTL_PY_DIR ${CMAKE_BINARY_DIR}/python)
set(LWRCTL_PY_PKG ${LWRCTL_PY_DIR}/lwrctl)

pybind11_add_module(lwrctl_python MODULE NO_EXTRAS
  src/module.cpp src/model.cpp src/controller.cpp src/sim.cpp src/can.cpp)
set_target_properties(lwrctl_python PROPERTIES OUTPUT_NAME _lwrctl
                                              LIBRARY_OUTPUT_DIRECTORY ${LWRCTL_PY_PKG})
target_link_libraries(lwrctl_python PRIVATE lwrctl_sim lwrctl_firmware lwrctl_model lwrctl_model_file lwrctl_hal)
lwrctl_warnings(lwrctl_python)

# A shared module needs position-independent code in every static library it links.
# Only these host copies change (PIC costs nothing measurable on x86-64; the embedded
# cross builds do not build this folder).
function(lwrctl_python_pic target)
  get_target_property(type ${target} TYPE)
  get_target_property(imported ${target} IMPORTED)
  if(imported OR NOT type STREQUAL "STATIC_LIBRARY")
    return()
  endif()
  get_target_property(done ${target} LWRCTL_PY_PIC_DONE)
  if(done)
    return()
  endif()
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON LWRCTL_PY_PIC_DONE ON)
  foreach(prop LINK_LIBRARIES INTERFACE_LINK_LIBRARIES)
    get_target_property(libs ${target} ${prop})
    if(libs)
      foreach(lib ${libs})
        if(TARGET ${lib})
          lwrctl_python_pic(${lib})
        endif()
      endforeach()
    endif()
  endforeach()
endfunction()
foreach(t lwrctl_sim lwrctl_firmware lwrctl_model lwrctl_model_file lwrctl_hal)
  lwrctl_python_pic(${t})
endforeach()

# The pure-Python part and the stubs, copied next to the extension.
file(GLOB LWRCTL_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lwrctl/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/lwrctl/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/lwrctl/py.typed)
set(LWRCTL_PY_COPIES)
foreach(src ${LWRCTL_PY_SOURCES})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${LWRCTL_PY_PKG}/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${LWRCTL_PY_PKG}/${name}
                     DEPENDS ${src} VERBATIM)
  list(APPEND LWRCTL_PY_COPIES ${LWRCTL_PY_PKG}/${name})
endforeach()
add_custom_target(lwrctl_python_package ALL DEPENDS ${LWRCTL_PY_COPIES})
add_dependencies(lwrctl_python lwrctl_python_package)

# Installed next to Debian's own modules: <prefix>/lib/python3/dist-packages/lwrctl.
set(LWRCTL_PY_INSTALL_DIR lib/python3/dist-packages CACHE STRING "Where cmake --install puts the lwrctl package")
install(TARGETS lwrctl_python LIBRARY DESTINATION ${LWRCTL_PY_INSTALL_DIR}/lwrctl COMPONENT python)
install(FILES ${LWRCTL_PY_SOURCES} DESTINATION ${LWRCTL_PY_INSTALL_DIR}/lwrctl COMPONENT python)

add_subdirectory(tests)
