# mic_plant: the native plant node (include/mic/plant/node.hpp is the cycle, src/main.cpp the process).
add_executable(mic_plant src/main.cpp)
target_include_directories(mic_plant PRIVATE include ${MIC_REPO_ROOT}/firmware/telemetry)
target_link_libraries(mic_plant PRIVATE mic_bus mic_lcm_types_cpp mic_sampler_static mujoco::mujoco
                      Threads::Threads mic_warnings)
set_target_properties(mic_plant PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${MIC_PLANT_OUT}
                      BUILD_RPATH ${_mj_dir})

# mic_plant_bench: the node's per-cycle physics without the bus (make bench; callgrind)
add_executable(mic_plant_bench src/bench.cpp)
target_link_libraries(mic_plant_bench PRIVATE mic_sampler_static mujoco::mujoco)
target_compile_options(mic_plant_bench PRIVATE -Wall -Wextra -Werror)
set_target_properties(mic_plant_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${MIC_PLANT_OUT} BUILD_RPATH ${_mj_dir})
