# Controller core: header-only MIC law (include/mic), the start-up scenario
# loader, the probe, the benchmark and the GoogleTest suites.
find_package(nlohmann_json 3 REQUIRED)

add_library(mic_core INTERFACE)
target_include_directories(mic_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mic_core INTERFACE Eigen3::Eigen)
target_compile_features(mic_core INTERFACE cxx_std_17)

# Start-up only: reads the scenario TOML (toml++, header-only, no exceptions).
# The key schema comes from scenarios/schema/keys.toml (one list of keys, rules and units, which
# mic_sffr's validator reads too); the generator needs only Python's standard library.
set(MIC_SCENARIO_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${MIC_SCENARIO_GEN_DIR}/mic_scenario_schema.hpp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${MIC_SCENARIO_GEN_DIR}
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/gen_scenario_schema.py
          ${MIC_SCENARIO_DIR}/schema/keys.toml ${MIC_SCENARIO_GEN_DIR}/mic_scenario_schema.hpp
  DEPENDS ${MIC_SCENARIO_DIR}/schema/keys.toml ${CMAKE_CURRENT_SOURCE_DIR}/gen_scenario_schema.py
  COMMENT "gen_scenario_schema.py scenarios/schema/keys.toml"
  VERBATIM)
add_library(mic_scenario STATIC src/scenario.cpp ${MIC_SCENARIO_GEN_DIR}/mic_scenario_schema.hpp)
target_include_directories(mic_scenario PRIVATE ${MIC_SCENARIO_GEN_DIR})
target_link_libraries(mic_scenario PUBLIC mic_core PRIVATE mic_warnings)
target_compile_definitions(mic_scenario PRIVATE TOML_EXCEPTIONS=0 TOML_HEADER_ONLY=1)

add_executable(mic_probe src/mic_probe.cpp)
target_link_libraries(mic_probe PRIVATE mic_scenario mic_core nlohmann_json::nlohmann_json mic_warnings)

add_executable(mic_bench_core bench/mic_bench_core.cpp)
target_link_libraries(mic_bench_core PRIVATE mic_scenario mic_core mic_warnings)
target_compile_definitions(mic_bench_core PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")

add_executable(mic_core_tests
  tests/test_model.cpp
  tests/test_scenario.cpp
  tests/test_closed_loop.cpp
  tests/test_filter.cpp
  tests/test_modes.cpp
  tests/test_supervisor.cpp
  tests/test_governor.cpp
  tests/test_laws.cpp
  tests/test_wheel.cpp)
target_link_libraries(mic_core_tests PRIVATE mic_scenario mic_core GTest::gtest_main mic_warnings)
target_compile_definitions(mic_core_tests PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
gtest_discover_tests(mic_core_tests DISCOVERY_TIMEOUT 60)

# Separate binary: EIGEN_RUNTIME_NO_MALLOC must be defined in every TU that
# includes Eigen, so it cannot share a binary with the other suites.
add_executable(mic_core_nomalloc_test tests/test_nomalloc.cpp)
target_link_libraries(mic_core_nomalloc_test PRIVATE mic_scenario mic_core GTest::gtest_main mic_warnings)
target_compile_definitions(mic_core_nomalloc_test PRIVATE EIGEN_RUNTIME_NO_MALLOC
  MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
target_compile_options(mic_core_nomalloc_test PRIVATE -UNDEBUG)  # keep eigen_assert: the guard
gtest_discover_tests(mic_core_nomalloc_test DISCOVERY_TIMEOUT 60)
