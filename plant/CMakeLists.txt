# The native plant: the mic.forces MuJoCo engine plugin, the sensor sampler and the plant node
# (mic_plant), all against the C library of the pinned mujoco wheel (mujoco-core ships the headers
# and libmujoco.so.<version>, but no unversioned link and no CMake config: it is imported here by
# its versioned path, with an RPATH). Added by the root CMakeLists.txt beside the firmware parts:
# the plant shares firmware/can (codec), firmware/bus (drivers, E2E) and the LCM types.
execute_process(
  COMMAND ${Python3_EXECUTABLE} -c
          "import mujoco, os; print(os.path.dirname(mujoco.HEADERS_DIR)); print(mujoco.__version__); print(os.path.dirname(mujoco.__file__))"
  OUTPUT_VARIABLE _mj OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _mj_rc ERROR_VARIABLE _mj_err)
if(NOT _mj_rc EQUAL 0)
  message(FATAL_ERROR "plant: cannot import mujoco with ${Python3_EXECUTABLE}: ${_mj_err} "
                      "(run `make setup`; mujoco is pinned in requirements.txt)")
endif()
string(REPLACE "\n" ";" _mj "${_mj}")
list(GET _mj 0 MIC_MUJOCO_INCLUDE)
list(GET _mj 1 MIC_MUJOCO_VERSION)
list(GET _mj 2 _mj_dir)
set(MIC_MUJOCO_LIB ${_mj_dir}/libmujoco.so.${MIC_MUJOCO_VERSION})
if(NOT EXISTS ${MIC_MUJOCO_LIB} OR NOT EXISTS ${MIC_MUJOCO_INCLUDE}/mujoco/mujoco.h)
  message(FATAL_ERROR "plant: the mujoco wheel has no ${MIC_MUJOCO_LIB} or headers in ${MIC_MUJOCO_INCLUDE}")
endif()
add_library(mujoco::mujoco SHARED IMPORTED GLOBAL)
set_target_properties(mujoco::mujoco PROPERTIES
  IMPORTED_LOCATION ${MIC_MUJOCO_LIB} IMPORTED_NO_SONAME OFF
  INTERFACE_SYSTEM_INCLUDE_DIRECTORIES ${MIC_MUJOCO_INCLUDE}
  INTERFACE_INCLUDE_DIRECTORIES ${MIC_MUJOCO_INCLUDE})

set(MIC_PLANT_OUT ${CMAKE_BINARY_DIR}/plant)
# same arithmetic in every host: no contraction into FMA
set(_c_flags -O2 -ffp-contract=off -Wall -Wextra -Werror -Wdouble-promotion -Wshadow)

# mic.forces: the engine plugin (loaded at run time with mj_loadPluginLibrary)
add_library(mic_forces SHARED plugin/mic_forces.c)
target_link_libraries(mic_forces PRIVATE mujoco::mujoco)
target_compile_options(mic_forces PRIVATE ${_c_flags})
set_target_properties(mic_forces PROPERTIES C_STANDARD 11 LIBRARY_OUTPUT_DIRECTORY ${MIC_PLANT_OUT}
                      BUILD_RPATH ${_mj_dir})

# the sensor sampler: static for the node, shared for the Python reference plant (ctypes)
add_library(mic_sampler_obj OBJECT sampler/mic_sampler.c)
target_include_directories(mic_sampler_obj PUBLIC sampler)
target_link_libraries(mic_sampler_obj PUBLIC mujoco::mujoco)
target_compile_options(mic_sampler_obj PRIVATE ${_c_flags})
set_target_properties(mic_sampler_obj PROPERTIES C_STANDARD 11 POSITION_INDEPENDENT_CODE ON)
add_library(mic_sampler SHARED $<TARGET_OBJECTS:mic_sampler_obj>)
target_link_libraries(mic_sampler PRIVATE mujoco::mujoco m)
set_target_properties(mic_sampler PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${MIC_PLANT_OUT} BUILD_RPATH ${_mj_dir})
add_library(mic_sampler_static STATIC $<TARGET_OBJECTS:mic_sampler_obj>)
target_include_directories(mic_sampler_static PUBLIC sampler)
target_link_libraries(mic_sampler_static PUBLIC mujoco::mujoco m)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/node/CMakeLists.txt)
  add_subdirectory(node)
endif()
