# Host-only reader of the parameter file model/lwr4.json (nlohmann_json into a plain
# struct): the KDL references (tests/model, bench/step/reference) and the Bullet
# simulation (sim_host) build their robots from it. Not part of the embedded model.
find_package(nlohmann_json 3 REQUIRED)

add_library(lwrctl_model_file STATIC src/params_file.cpp)
target_include_directories(lwrctl_model_file PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(lwrctl_model_file PRIVATE nlohmann_json::nlohmann_json)
target_compile_features(lwrctl_model_file PUBLIC cxx_std_20)
target_compile_definitions(lwrctl_model_file PRIVATE LWRCTL_MODEL_PARAMS_PATH="${LWRCTL_MODEL_PARAMS}")
lwrctl_warnings(lwrctl_model_file)
