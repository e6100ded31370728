# Telemetry of both nodes: SPSC queue, robot-sized records and the LCM publisher (header-only).
if(NOT TARGET mic_lcm_types_cpp)
  message(WARNING "firmware/telemetry: lcm_types not configured (mic_lcm_types_cpp missing): skipped")
  return()
endif()

# header-only: the queue, the robot-sized records (sized.h), the publisher template (publisher.h)
# of both nodes, the transport rule (transport.h)
add_library(mic_telemetry INTERFACE)
target_include_directories(mic_telemetry INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mic_telemetry INTERFACE mic_lcm_types_cpp Threads::Threads)

add_executable(mic_telemetry_bench telemetry_bench.cc)
target_link_libraries(mic_telemetry_bench PRIVATE mic_telemetry mic_warnings)

add_executable(test_telemetry test_spsc_queue.cc test_publisher.cc)
target_link_libraries(test_telemetry PRIVATE mic_telemetry mic_alloc_counter GTest::gtest_main mic_warnings)
gtest_discover_tests(test_telemetry DISCOVERY_TIMEOUT 30)
# The UDP multicast test, inside a private network namespace (skipped, exit 77,
# where none can be created).
add_test(NAME telemetry_lcm_udpm
  COMMAND ${MIC_REPO_ROOT}/tools/netns-run $<TARGET_FILE:test_telemetry>
          --gtest_filter=PublisherUdpm.*)
set_tests_properties(telemetry_lcm_udpm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)

# The telemetry logger of run_stack (lcm-logger without the 30-message
# subscription queue limit; see lcm_logger.cc).
add_executable(mic_lcm_logger lcm_logger.cc)
target_link_libraries(mic_lcm_logger PRIVATE mic_lcm_types_cpp Threads::Threads mic_version mic_warnings)
# A stop signal (SIGINT, SIGTERM) while it waits is the normal end: exit 0, log written
add_test(NAME telemetry_logger_stops_on_signal
  COMMAND ${MIC_REPO_ROOT}/tools/netns-run bash ${CMAKE_CURRENT_SOURCE_DIR}/test_logger_stop.sh
          $<TARGET_FILE:mic_lcm_logger>)
set_tests_properties(telemetry_logger_stops_on_signal PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
