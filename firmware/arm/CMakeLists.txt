# Host side of the Cortex-M build (firmware/arm/README.md): the generator of
# the target's configuration header, the host build of the replay harness,
# the recorder of the replayed measurements, and the fixed-point tests.
# The cross build itself is firmware/arm/target (make firmware-arm).
add_executable(mic_config_header host/config_header.cpp)
target_link_libraries(mic_config_header PRIVATE mic_scenario mic_core mic_warnings)

foreach(scalar double float)
  add_executable(mic_replay_host_${scalar} host/replay_host.cpp)
  target_include_directories(mic_replay_host_${scalar} PRIVATE harness)
  target_link_libraries(mic_replay_host_${scalar} PRIVATE mic_scenario mic_core mic_warnings)
  target_compile_definitions(mic_replay_host_${scalar} PRIVATE MIC_SCALAR=${scalar})
endforeach()

# Closed loop of the paper's robot in the core's test plant (firmware/core/tests/plant.hpp,
# which reports through GoogleTest's EXPECT macros, hence gtest).
add_executable(mic_replay_record host/record.cpp)
target_include_directories(mic_replay_record PRIVATE harness ${CMAKE_CURRENT_SOURCE_DIR}/../core/tests)
target_link_libraries(mic_replay_record PRIVATE mic_scenario mic_core GTest::gtest mic_warnings)
target_compile_definitions(mic_replay_record PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")

# mic::Fixed (firmware/core/include/mic/fixed.hpp) and Controller<Fixed>.
add_executable(mic_fixed_tests tests/test_fixed.cpp)
target_link_libraries(mic_fixed_tests PRIVATE mic_scenario mic_core GTest::gtest_main mic_warnings)
target_compile_definitions(mic_fixed_tests PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
gtest_discover_tests(mic_fixed_tests DISCOVERY_TIMEOUT 60)

add_executable(mic_replay_host_fixed host/replay_host.cpp)
target_include_directories(mic_replay_host_fixed PRIVATE harness)
target_link_libraries(mic_replay_host_fixed PRIVATE mic_scenario mic_core mic_warnings)
target_compile_definitions(mic_replay_host_fixed PRIVATE MIC_SCALAR=mic::Fixed MIC_FIXED)
