# The controller application mic_controller: the cycle logic as small headers
# (include/mic/app), main.cpp around it, GoogleTests against a fake bus driver.
if(NOT TARGET mic_telemetry)
  message(WARNING "firmware/app: mic_telemetry missing (lcm_types not configured): mic_controller skipped")
  return()
endif()

add_library(mic_app STATIC src/options.cpp)
target_include_directories(mic_app PUBLIC include)
target_link_libraries(mic_app PUBLIC mic_core mic_bus mic_telemetry PRIVATE mic_warnings)

# One executable per controller scalar (src/main.cpp): mic_controller is double, the reference;
# mic_controller_float and mic_controller_fixed (mic::Fixed, Q31.32: firmware/arm/README.md) run
# the same cycle, bus and telemetry with Controller<float> / Controller<Fixed>
# (make run CONTROLLER=build/firmware/app/mic_controller_fixed).
foreach(variant "" _float _fixed)
  add_executable(mic_controller${variant} src/main.cpp)
  target_link_libraries(mic_controller${variant} PRIVATE mic_app mic_scenario mic_version mic_warnings Threads::Threads)
  target_compile_definitions(mic_controller${variant} PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
endforeach()
target_compile_definitions(mic_controller_float PRIVATE MIC_CONTROLLER_FLOAT)
target_compile_definitions(mic_controller_fixed PRIVATE MIC_CONTROLLER_FIXED)

add_executable(mic_app_tests
  tests/test_cycle.cpp
  tests/test_units.cpp)
target_link_libraries(mic_app_tests PRIVATE mic_app mic_scenario mic_alloc_counter GTest::gtest_main mic_warnings)
target_compile_definitions(mic_app_tests PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
gtest_discover_tests(mic_app_tests DISCOVERY_TIMEOUT 60)
