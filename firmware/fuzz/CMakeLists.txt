# Fuzz targets of the decoders that run on untrusted bytes (see README.md).
#  - every build: <target>_replay runs the committed corpus and crash
#    reproducers (corpus/<target>, regressions/<target>) plus deterministic
#    mutations of them, as ctest fuzz_replay.<target> (any compiler);
#  - MIC_FUZZ=ON with clang: <target> is a libFuzzer binary
#    (-fsanitize=fuzzer,address,undefined), driven by mic_sffr/fuzz/run.py.
option(MIC_FUZZ "build the libFuzzer binaries (clang)" OFF)

set(MIC_FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(_mic_fuzz_targets fuzz_msgpack_wire fuzz_codec_e2e fuzz_scenario)
set(_libs_fuzz_msgpack_wire mic_bus)
set(_libs_fuzz_codec_e2e mic_bus)
set(_libs_fuzz_scenario mic_scenario mic_core)
if(TARGET mic_app)
  list(APPEND _mic_fuzz_targets fuzz_frames)
  set(_libs_fuzz_frames mic_app mic_scenario)
endif()

foreach(t ${_mic_fuzz_targets})
  if(MIC_FUZZ)
    add_executable(${t} ${t}.cpp)
    target_compile_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
    target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(${t} PRIVATE ${_libs_${t}} mic_warnings)
    target_compile_definitions(${t} PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
  else()
    add_executable(${t}_replay ${t}.cpp replay_main.cpp)
    target_link_libraries(${t}_replay PRIVATE ${_libs_${t}} mic_warnings)
    target_compile_definitions(${t}_replay PRIVATE MIC_SCENARIO_DIR="${MIC_SCENARIO_DIR}")
    set(_dirs ${MIC_FUZZ_DIR}/corpus/${t})
    if(EXISTS ${MIC_FUZZ_DIR}/regressions/${t})
      list(APPEND _dirs ${MIC_FUZZ_DIR}/regressions/${t})
    endif()
    add_test(NAME fuzz_replay.${t} COMMAND ${t}_replay --mutate 200 ${_dirs})
    set_tests_properties(fuzz_replay.${t} PROPERTIES TIMEOUT 60)
  endif()
endforeach()
