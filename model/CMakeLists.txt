# Analytic LWR4 model: generated code (model/gen/, from model/lwr4.json by
# model/generator/generate.py) behind the hand-written facade in include/.
# Embedded code: fixed-size Eigen, no exceptions, no RTTI, no heap.
# The generated code and the facade's binding to it (bridge/) are private: consumers see
# only the facade, so the generated code's names and signatures never reach them.
add_library(lwrctl_model STATIC src/lwr4.cpp)
target_include_directories(lwrctl_model
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/gen ${CMAKE_CURRENT_SOURCE_DIR}/bridge)
target_link_libraries(lwrctl_model PUBLIC Eigen3::Eigen)
target_compile_features(lwrctl_model PUBLIC cxx_std_20)
lwrctl_embedded(lwrctl_model)

# The generated templates themselves (gen/lwr4_gen.hpp) and gen_state() (bridge/), for the
# few host programs that instantiate them directly: the dual-number and heap-freedom tests
# and the model benchmarks. Everything else links lwrctl_model only.
add_library(lwrctl_model_gen INTERFACE)
target_include_directories(lwrctl_model_gen INTERFACE
  ${CMAKE_CURRENT_SOURCE_DIR}/gen ${CMAKE_CURRENT_SOURCE_DIR}/bridge)
target_link_libraries(lwrctl_model_gen INTERFACE lwrctl_model)

# Where the generator and its input live (the regeneration test needs them).
set(LWRCTL_MODEL_GENERATOR ${CMAKE_CURRENT_SOURCE_DIR}/generator/generate.py CACHE INTERNAL "")
set(LWRCTL_MODEL_PARAMS ${CMAKE_CURRENT_SOURCE_DIR}/lwr4.json CACHE INTERNAL "")
set(LWRCTL_MODEL_GEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/gen CACHE INTERNAL "")
