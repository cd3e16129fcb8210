# Controller-observer (issue 3): header templates in include/, the three paper
# cases instantiated in src/controller_case_*.cpp. Embedded code: fixed-size Eigen, no
# exceptions, no RTTI, no heap; links only Eigen and lwrctl_model.
add_library(lwrctl_firmware STATIC src/linalg.cpp src/collision.cpp src/sensing.cpp src/controller_case_i.cpp src/controller_case_ii.cpp
                                   src/controller_case_iii.cpp)
target_include_directories(lwrctl_firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lwrctl_firmware PUBLIC lwrctl_model Eigen3::Eigen)
target_compile_features(lwrctl_firmware PUBLIC cxx_std_20)
lwrctl_embedded(lwrctl_firmware)
# Inlining budget (issue 23, docs/performance.md "The floor of the control cycle"): each
# controller_case_*.cpp holds one whole cycle, whose Eigen fixed-size kernels (a Vec7 copy,
# a 7 x 7 times vector product, the small factors' solves) are tiny functions; GCC's default
# limit on a translation unit's growth by inlining (40 %) stopped inlining them there, so
# the cycle called them out of line (about 700 instructions per step() on x86-64). 100 %
# inlines them; the object code does not grow (the calls cost more than the kernels).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(lwrctl_firmware PRIVATE --param=inline-unit-growth=100)
endif()
