# The bus seam (header-first: include/mic/bus/*.hpp), its two drivers, the
# E2E layer, tools and tests. Needs firmware/can (mic_can_codec).
find_package(nlohmann_json 3 REQUIRED)

add_library(mic_bus STATIC
  src/socketcan_driver.cpp
  src/udp_multicast_driver.cpp
  src/factory.cpp
  src/fault_driver.cpp
  src/secoc.cpp)
target_include_directories(mic_bus PUBLIC include)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
target_link_libraries(mic_bus PUBLIC mic_can_codec mic_runtime PRIVATE OpenSSL::Crypto mic_warnings)

# mic_bus_probe: send / receive test traffic on any transport (interop tests, debugging).
add_executable(mic_bus_probe tools/mic_bus_probe.cpp)
target_link_libraries(mic_bus_probe PRIVATE mic_bus mic_warnings)

# mic_bus_logger: every frame in candump -l format (the bus log of make run).
add_executable(mic_bus_logger tools/mic_bus_logger.cpp)
target_link_libraries(mic_bus_logger PRIVATE mic_bus mic_warnings)

# mic_secoc_bench: SecOC sign / verify cost per frame (make bench section 5).
add_executable(mic_secoc_bench tools/mic_secoc_bench.cpp)
target_link_libraries(mic_secoc_bench PRIVATE mic_bus mic_warnings)

# mic_bus_pingpong: round-trip latency of one frame between two processes.
add_executable(mic_bus_pingpong tools/mic_bus_pingpong.cpp)
target_link_libraries(mic_bus_pingpong PRIVATE mic_bus mic_warnings)

add_executable(mic_bus_tests
  tests/test_e2e.cpp
  tests/test_msgpack_wire.cpp
  tests/test_golden.cpp
  tests/test_factory.cpp
  tests/test_fault_driver.cpp
  tests/test_secoc.cpp
  tests/test_udp_loopback.cpp)
target_link_libraries(mic_bus_tests PRIVATE mic_bus mic_alloc_counter mic_warnings GTest::gtest_main
                      nlohmann_json::nlohmann_json)
target_compile_definitions(mic_bus_tests PRIVATE
  MIC_GOLDEN_FRAMES="${MIC_REPO_ROOT}/tests/bus/golden_frames.json")
gtest_discover_tests(mic_bus_tests)
# The UDP multicast loopback tests skip outside a private network namespace (MIC_BUS_NETNS);
# here they run inside one, so ctest (and the sanitizer builds, make test-asan / test-tsan) covers
# the udp driver too. Skipped (exit 77) where no namespace can be created.
add_test(NAME bus_udp_loopback_netns
  COMMAND ${CMAKE_COMMAND} -E env MIC_BUS_NETNS=1 ${MIC_REPO_ROOT}/tools/netns-run
          $<TARGET_FILE:mic_bus_tests> --gtest_filter=UdpLoopback.*)
set_tests_properties(bus_udp_loopback_netns PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 60)
