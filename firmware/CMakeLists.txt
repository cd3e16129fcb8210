# Controller-observer (issue 3): header templates in include/, the three paper
# cases instantiated in src/controller_case_*.cpp. Embedded code: fixed-size Eigen, no
# exceptions, no RTTI, no heap; links only Eigen and lwrctl_model.
add_library(lwrctl_firmware STATIC src/linalg.cpp src/collision.cpp src/sensing.cpp src/controller_case_i.cpp src/controller_case_ii.cpp
                                   src/controller_case_iii.cpp)
target_include_directories(lwrctl_firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lwrctl_firmware PUBLIC lwrctl_model Eigen3::Eigen)
target_compile_features(lwrctl_firmware PUBLIC cxx_std_20)
lwrctl_embedded(lwrctl_firmware)
