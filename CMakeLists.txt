# The project's one CMake build: the controller firmware (firmware/), the native plant (plant/)
# beside it on the same bus and telemetry libraries, and the generated telemetry types
# (lcm_types/). Driven by the top-level Makefile (`make build`: cmake -S . -B build/firmware).
# Each part keeps its binary folder under the build folder by its own name (build/firmware/app,
# build/firmware/plant, ...), which the tools and tests find through mic_sffr/paths.py.
# The Cortex-M7 image is a project of its own (firmware/arm/target, cross toolchain).
cmake_minimum_required(VERSION 3.25)
project(mic_sffr LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(GTest REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
find_package(Threads REQUIRED)
enable_testing()
include(GoogleTest)

# Warnings of the embedded discipline; every project target uses these.
add_library(mic_warnings INTERFACE)
target_compile_options(mic_warnings INTERFACE
  -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow -Wpedantic)

set(MIC_REPO_ROOT ${CMAKE_CURRENT_SOURCE_DIR})
set(MIC_SCENARIO_DIR ${MIC_REPO_ROOT}/scenarios)

# The project's version, one source: VERSION at the root (pyproject.toml reads it too). The
# binaries' --version prints it from this generated header.
file(STRINGS ${MIC_REPO_ROOT}/VERSION MIC_SFFR_VERSION LIMIT_COUNT 1)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${MIC_REPO_ROOT}/VERSION)
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/mic_version.h
     CONTENT "// generated from VERSION by CMakeLists.txt\n#pragma once\n#define MIC_SFFR_VERSION \"@MIC_SFFR_VERSION@\"\n")
add_library(mic_version INTERFACE)
target_include_directories(mic_version INTERFACE ${CMAKE_BINARY_DIR}/generated)

# LCM telemetry types (generated C++/Python/Java), before the parts that use them.
add_subdirectory(lcm_types ${CMAKE_BINARY_DIR}/lcm_types)

# The firmware's parts, each in its own folder.
foreach(part testing runtime core can bus telemetry app arm fuzz)
  add_subdirectory(firmware/${part} ${CMAKE_BINARY_DIR}/${part})
endforeach()

# The native plant (plugin, sampler, node): a host program beside the firmware.
add_subdirectory(plant ${CMAKE_BINARY_DIR}/plant_build)
