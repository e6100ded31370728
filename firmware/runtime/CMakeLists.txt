# The node runtime: what both real-time nodes (firmware/app's mic_controller and plant/node's
# mic_plant) set up and measure the same way, written once: the real-time set-up of the calling
# thread (mic/rt/realtime.hpp), the PM QoS idle-latency request (mic/rt/cpu_latency.hpp) and the
# duration histogram of their summaries (mic/rt/histogram.hpp). Header-only, host (Linux) only.
add_library(mic_runtime INTERFACE)
target_include_directories(mic_runtime INTERFACE include)

add_executable(mic_runtime_tests tests/test_cpu_latency.cpp tests/test_runtime.cpp)
target_link_libraries(mic_runtime_tests PRIVATE mic_runtime mic_warnings GTest::gtest_main Threads::Threads)
gtest_discover_tests(mic_runtime_tests DISCOVERY_TIMEOUT 60)
