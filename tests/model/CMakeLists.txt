# Model verification (docs/model.md): against Orocos KDL built from the same parameter
# file, against itself, heap-freedom, the generator's checks and the regeneration test.
find_package(orocos_kdl REQUIRED)

# KDL reference + shared checks; also used by bench/model and lwrctl_model_report.
add_library(lwrctl_model_kdlref STATIC kdl_reference.cpp model_checks.cpp)
target_include_directories(lwrctl_model_kdlref PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(lwrctl_model_kdlref SYSTEM PUBLIC ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(lwrctl_model_kdlref PUBLIC lwrctl_model ${orocos_kdl_LIBRARIES}
                                          PRIVATE lwrctl_model_file)
lwrctl_warnings(lwrctl_model_kdlref)
# model_checks.cpp instantiates the generated templates with dual numbers.
target_link_libraries(lwrctl_model_kdlref PRIVATE lwrctl_model_gen)

add_executable(lwrctl_tests_model test_model_kdl.cpp test_model_dual.cpp test_model_sincos.cpp)
target_link_libraries(lwrctl_tests_model PRIVATE lwrctl_model_kdlref GTest::gtest_main)
target_link_libraries(lwrctl_tests_model PRIVATE lwrctl_model_gen)  # test_model_dual.cpp
lwrctl_warnings(lwrctl_tests_model)
gtest_discover_tests(lwrctl_tests_model DISCOVERY_MODE PRE_TEST)

add_executable(lwrctl_tests_model_alloc test_model_alloc.cpp)
target_link_libraries(lwrctl_tests_model_alloc PRIVATE lwrctl_model lwrctl_test_alloc GTest::gtest_main)
target_link_libraries(lwrctl_tests_model_alloc PRIVATE lwrctl_model_gen)  # the templates, too
target_compile_definitions(lwrctl_tests_model_alloc PRIVATE EIGEN_RUNTIME_NO_MALLOC)
lwrctl_warnings(lwrctl_tests_model_alloc)
gtest_discover_tests(lwrctl_tests_model_alloc DISCOVERY_MODE PRE_TEST)

# Generator: rejects inconsistent parameter sets; committed model/gen/ is reproducible.
add_test(NAME model.generator_rejects_inconsistent_parameters
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_generator.py
                 --generator ${LWRCTL_MODEL_GENERATOR} --params ${LWRCTL_MODEL_PARAMS} --tmp ${CMAKE_CURRENT_BINARY_DIR}/gen_reject)
add_test(NAME model.regeneration_matches_committed
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_regeneration.py
                 --generator ${LWRCTL_MODEL_GENERATOR} --params ${LWRCTL_MODEL_PARAMS}
                 --committed ${LWRCTL_MODEL_GEN_DIR} --tmp ${CMAKE_CURRENT_BINARY_DIR}/gen_regen)
set_tests_properties(model.regeneration_matches_committed PROPERTIES TIMEOUT 180)
