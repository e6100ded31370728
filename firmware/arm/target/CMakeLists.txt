# Cross build of the controller core for a Cortex-M7 (QEMU mps2-an500):
# one replay ELF per scalar, the paper's robot configured from a header that
# mic_config_header (host build) generates from the scenario file.
# Driven by `make firmware-arm` (toolchain-cortex-m7.cmake).
cmake_minimum_required(VERSION 3.25)
project(mic_firmware_arm LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

set(MIC_CONFIG_HEADER_TOOL "" CACHE FILEPATH "host mic_config_header (build/firmware/arm/mic_config_header)")
set(MIC_SCENARIO_FILE "" CACHE FILEPATH "scenario TOML whose robot the target is configured for")
set(EIGEN3_INCLUDE_DIR /usr/include/eigen3 CACHE PATH "Eigen 3.4 headers (header-only)")
if(NOT EXISTS "${MIC_CONFIG_HEADER_TOOL}")
  message(FATAL_ERROR "MIC_CONFIG_HEADER_TOOL '${MIC_CONFIG_HEADER_TOOL}' does not exist (make build first)")
endif()
if(NOT EXISTS "${MIC_SCENARIO_FILE}")
  message(FATAL_ERROR "MIC_SCENARIO_FILE '${MIC_SCENARIO_FILE}' does not exist")
endif()

set(repo ${CMAKE_CURRENT_SOURCE_DIR}/../../..)
# The header depends on the scenario and every file it extends (the scenario folder).
file(GLOB scenario_files ${repo}/scenarios/*.toml)
set(gen_dir ${CMAKE_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${gen_dir}/mic_scenario_config.hpp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen_dir}
  COMMAND ${MIC_CONFIG_HEADER_TOOL} ${MIC_SCENARIO_FILE} ${gen_dir}/mic_scenario_config.hpp
  DEPENDS ${MIC_CONFIG_HEADER_TOOL} ${MIC_SCENARIO_FILE} ${scenario_files}
  COMMENT "mic_config_header: ${MIC_SCENARIO_FILE}")
add_custom_target(mic_scenario_config DEPENDS ${gen_dir}/mic_scenario_config.hpp)

# No heap (allocator.cpp): every allocation entry point is wrapped. The C
# library's allocator and operator new have no wrapper, so a reference to one
# fails the link; malloc/calloc/realloc/free (Eigen's unreachable fallback for
# run-time-sized temporaries) are wrapped by traps that end the run.
set(mic_no_heap
  malloc calloc realloc free _malloc_r _calloc_r _realloc_r _free_r memalign aligned_alloc
  posix_memalign _sbrk _sbrk_r _Znwj _Znaj _ZnwjRKSt9nothrow_t _ZnajRKSt9nothrow_t
  _ZnwjSt11align_val_t _ZnajSt11align_val_t)
set(wrap_flags)
foreach(f ${mic_no_heap})
  list(APPEND wrap_flags "-Wl,--wrap=${f}")
endforeach()

set(ld_script ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an500.ld)
foreach(scalar double float)
  set(t mic_replay_${scalar})
  add_executable(${t} startup.cpp allocator.cpp replay_main.cpp)
  add_dependencies(${t} mic_scenario_config)
  set_target_properties(${t} PROPERTIES SUFFIX ".elf")
  target_include_directories(${t} PRIVATE ${repo}/firmware/core/include ${CMAKE_CURRENT_SOURCE_DIR}
    ${CMAKE_CURRENT_SOURCE_DIR}/../harness ${gen_dir})
  target_include_directories(${t} SYSTEM PRIVATE ${EIGEN3_INCLUDE_DIR})
  target_compile_definitions(${t} PRIVATE MIC_SCALAR=${scalar} NDEBUG EIGEN_NO_DEBUG EIGEN_NO_IO)
  # -ffp-contract=off: no fused multiply-add (the M7 has VFMA; the x86-64 host build has no FMA
  # without -march), so the target rounds every product as the host does. Measured, fig4_mdes_1
  # 20 s from the stack's bus log: float on target within 1e-5 of host float in 99.5 % of the
  # cycles (61.6 % with contraction, max 1.4e-3 -> 1.1e-4); what remains is newlib's vs glibc's
  # sinf/cosf/expf.
  target_compile_options(${t} PRIVATE -O2 -g -ffp-contract=off -fno-exceptions -fno-rtti -fno-threadsafe-statics
    -fno-unwind-tables -fno-asynchronous-unwind-tables -ffunction-sections -fdata-sections
    -fstack-usage -fcallgraph-info=su
    -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow -Wpedantic)
  target_link_options(${t} PRIVATE -nostartfiles --specs=nano.specs -T${ld_script} -Wl,--gc-sections
    -Wl,-Map=${CMAKE_BINARY_DIR}/${t}.map -Wl,--print-memory-usage ${wrap_flags})
  set_target_properties(${t} PROPERTIES LINK_DEPENDS ${ld_script})
endforeach()
