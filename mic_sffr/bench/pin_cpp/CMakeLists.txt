# C++ Pinocchio baseline of mic_sffr/bench/pin_baseline.py. Built at bench time into
# build/bench/pin_cpp against the headers and CMake config that the `pin` wheel ships
# (CMAKE_PREFIX_PATH = .venv/.../site-packages/cmeel.prefix). Not part of the firmware
# build: Pinocchio's headers are not -Wconversion/-Werror clean.
cmake_minimum_required(VERSION 3.22)
project(pin_bench LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# The wheel's Pinocchio config asks for urdfdom_headers, whose CMake config the cmeel wheels
# do not ship (nor its headers). This baseline builds its model in code, no URDF: an empty
# stand-in config satisfies the dependency check.
if(NOT urdfdom_headers_DIR)
  set(_stub ${CMAKE_BINARY_DIR}/stub-urdfdom_headers)
  file(WRITE ${_stub}/urdfdom_headersConfig.cmake
    "# stand-in written by mic_sffr/bench/pin_cpp/CMakeLists.txt (no URDF parsing here)\n"
    "if(NOT TARGET urdfdom_headers::urdfdom_headers)\n"
    "  add_library(urdfdom_headers::urdfdom_headers INTERFACE IMPORTED)\n"
    "endif()\n"
    "set(urdfdom_headers_VERSION 1.1.0)\n")
  file(WRITE ${_stub}/urdfdom_headersConfigVersion.cmake
    "set(PACKAGE_VERSION 1.1.0)\nset(PACKAGE_VERSION_COMPATIBLE TRUE)\n")
  set(urdfdom_headers_DIR ${_stub})
endif()
find_package(pinocchio REQUIRED)
add_executable(pin_bench pin_bench.cpp)
target_link_libraries(pin_bench PRIVATE pinocchio::pinocchio)
target_compile_options(pin_bench PRIVATE -O3 -DNDEBUG)
set_target_properties(pin_bench PROPERTIES BUILD_RPATH "${CMAKE_PREFIX_PATH}/lib")
