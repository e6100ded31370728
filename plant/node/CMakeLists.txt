# mic_plant: the native plant node (include/mic/plant/node.hpp is the cycle, src/main.cpp the process).
add_executable(mic_plant src/main.cpp)
target_include_directories(mic_plant PRIVATE include ${MIC_REPO_ROOT}/firmware/telemetry)
target_link_libraries(mic_plant PRIVATE mic_bus mic_telemetry mic_lcm_types_cpp mic_sampler_static mujoco::mujoco
                      Threads::Threads mic_version mic_warnings)
set_target_properties(mic_plant PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${MIC_PLANT_OUT}
                      BUILD_RPATH ${_mj_dir})

# mic_plant_bench: the node's per-cycle physics without the bus (make bench; callgrind)
add_executable(mic_plant_bench src/bench.cpp)
target_link_libraries(mic_plant_bench PRIVATE mic_sampler_static mujoco::mujoco)
target_compile_options(mic_plant_bench PRIVATE -Wall -Wextra -Werror)
set_target_properties(mic_plant_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${MIC_PLANT_OUT} BUILD_RPATH ${_mj_dir})

# the build whose plugin the Python MJCF writer loads: this one, except in a sanitizer build,
# whose instrumented plugin cannot load into an uninstrumented Python (Makefile test-asan/-tsan)
set(MIC_PY_NATIVE_DIR ${CMAKE_BINARY_DIR} CACHE PATH "build folder of the native plant libraries Python loads")
# tests of the node's parts on fig4_mdes_1's compiled MJCF (written here by mic_sffr)
set(_test_model ${CMAKE_CURRENT_BINARY_DIR}/fig4_mdes_1.xml)
add_custom_command(OUTPUT ${_test_model}
  COMMAND ${CMAKE_COMMAND} -E env MIC_BUILD_DIR=${CMAKE_BINARY_DIR} MIC_PY_NATIVE_DIR=${MIC_PY_NATIVE_DIR}
          ${Python3_EXECUTABLE} -m mic_sffr.plant mjcf --scenario fig4_mdes_1 -o ${_test_model}
  DEPENDS mic_forces ${MIC_REPO_ROOT}/mic_sffr/plant/model.py ${MIC_REPO_ROOT}/scenarios/base.toml
          ${MIC_REPO_ROOT}/scenarios/fig4_mdes_1.toml
  WORKING_DIRECTORY ${MIC_REPO_ROOT} COMMENT "mic_sffr.plant mjcf fig4_mdes_1 (node tests)" VERBATIM)
add_executable(mic_plant_tests tests/test_node.cpp ${_test_model})
target_include_directories(mic_plant_tests PRIVATE include ${MIC_REPO_ROOT}/firmware/telemetry)
target_link_libraries(mic_plant_tests PRIVATE mic_bus mic_lcm_types_cpp mic_sampler_static mujoco::mujoco
                      GTest::gtest_main mic_warnings)
target_compile_definitions(mic_plant_tests PRIVATE MIC_TEST_MODEL="${_test_model}"
                           MIC_FORCES_PLUGIN="$<TARGET_FILE:mic_forces>")
set_target_properties(mic_plant_tests PROPERTIES BUILD_RPATH ${_mj_dir})
gtest_discover_tests(mic_plant_tests)
