# Firmware of the MIC controller: header-only control core, bus layer,
# telemetry, and the controller application. Driven by the top-level Makefile.
cmake_minimum_required(VERSION 3.25)
project(mic_firmware LANGUAGES C CXX)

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

set(MIC_REPO_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/..)
set(MIC_SCENARIO_DIR ${MIC_REPO_ROOT}/scenarios)

# The project's version, one source: VERSION at the root (pyproject.toml reads it too). The
# binaries' --version prints it from this generated header.
file(STRINGS ${MIC_REPO_ROOT}/VERSION MIC_SFFR_VERSION LIMIT_COUNT 1)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${MIC_REPO_ROOT}/VERSION)
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/mic_version.h
     CONTENT "// generated from VERSION by firmware/CMakeLists.txt\n#pragma once\n#define MIC_SFFR_VERSION \"@MIC_SFFR_VERSION@\"\n")
add_library(mic_version INTERFACE)
target_include_directories(mic_version INTERFACE ${CMAKE_BINARY_DIR}/generated)

# LCM telemetry types (generated C++/Python/Java), before the parts that use them.
if(EXISTS ${MIC_REPO_ROOT}/lcm_types/CMakeLists.txt)
  add_subdirectory(${MIC_REPO_ROOT}/lcm_types ${CMAKE_BINARY_DIR}/lcm_types)
endif()

# Each part lives in its own folder and adds itself when present.
foreach(part testing core can bus telemetry app bench arm fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()

# The native plant (plugin, sampler, node): a host program beside the firmware, on the same bus
# and telemetry libraries.
add_subdirectory(${MIC_REPO_ROOT}/plant ${CMAKE_BINARY_DIR}/plant_build)
