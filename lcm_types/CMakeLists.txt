# LCM telemetry types of the project (lcm_types/*.lcm), generated at build time
# by the pinned `lcm` wheel's lcm-gen, for C++, Python and Java. Included from
# the root CMakeLists.txt; outputs go to ${CMAKE_CURRENT_BINARY_DIR}
# (build/firmware/lcm_types), never into the source tree.
#
# Targets:
#   mic_lcm_types_cpp   INTERFACE: include dir with mic_lcm/*.hpp and
#                       mic_lcm_channels.h, links the wheel's liblcm (lcm::lcm)
#   mic_lcm_types_py    the Python package mic_lcm in lcm_types/python
#                       (mic_sffr/telemetry/telemetry_types.py imports it by file location)
#   mic_lcm_types_jar   mic_lcm_types.jar (javac against the wheel's lcm.jar),
#                       what lcm-spy needs to decode the channels
# Variables for other folders: MIC_LCM_PREFIX (wheel root), MIC_LCM_JAR,
# MIC_LCM_TYPES_JAR, MIC_LCM_PYTHON_DIR, MIC_LCM_BIN_DIR.

# --- find the wheel (site-packages of the interpreter CMake was given) -------
if(NOT MIC_LCM_PREFIX)
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c
      "import lcm, os; print(os.path.dirname(os.path.dirname(lcm.__file__)))"
    OUTPUT_VARIABLE _mic_site OUTPUT_STRIP_TRAILING_WHITESPACE
    RESULT_VARIABLE _mic_rc ERROR_VARIABLE _mic_err)
  if(NOT _mic_rc EQUAL 0)
    message(FATAL_ERROR "lcm_types: cannot import the `lcm` wheel with ${Python3_EXECUTABLE}: "
      "${_mic_err} (run `make setup`; lcm is pinned in requirements.txt)")
  endif()
  set(MIC_LCM_PREFIX ${_mic_site} CACHE PATH "root of the lcm wheel (bin/, lib/, share/java/)")
endif()
find_package(lcm 1.5 CONFIG REQUIRED PATHS ${MIC_LCM_PREFIX}/lib/lcm/cmake NO_DEFAULT_PATH)
set(MIC_LCM_BIN_DIR ${MIC_LCM_PREFIX}/bin CACHE INTERNAL "")
set(MIC_LCM_JAR ${MIC_LCM_PREFIX}/share/java/lcm.jar CACHE INTERNAL "")
get_target_property(_mic_lcm_gen lcm-gen IMPORTED_LOCATION_RELEASE)

file(GLOB MIC_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
set(_gen ${CMAKE_CURRENT_BINARY_DIR})
set(_names "")
foreach(f ${MIC_LCM_FILES})
  get_filename_component(n ${f} NAME_WE)
  list(APPEND _names ${n})
endforeach()

# --- channel names: lcm_types/channels.txt -> mic_lcm_channels.h -----------
set(_chan_txt ${CMAKE_CURRENT_SOURCE_DIR}/channels.txt)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_chan_txt})
file(STRINGS ${_chan_txt} _chan_lines REGEX "^[A-Z]")
set(_chan_body "")
foreach(line ${_chan_lines})
  string(REGEX MATCH "^([A-Z0-9_]+)[ \t]+([a-z0-9_]+)" _m "${line}")
  if(NOT _m OR NOT CMAKE_MATCH_2 IN_LIST _names)
    message(FATAL_ERROR "lcm_types/channels.txt: bad line '${line}' (want CHANNEL type_t rate, type one of ${_names})")
  endif()
  string(APPEND _chan_body "// type mic_lcm::${CMAKE_MATCH_2}\ninline constexpr const char k${CMAKE_MATCH_1}[] = \"${CMAKE_MATCH_1}\";\n")
endforeach()
file(STRINGS ${_chan_txt} _url_lines REGEX "^url[ \t]")
list(LENGTH _url_lines _n_url)
if(NOT _n_url EQUAL 1)
  message(FATAL_ERROR "lcm_types/channels.txt: want exactly one 'url URL' line, found ${_n_url}")
endif()
string(REGEX REPLACE "^url[ \t]+([^ \t#]+).*" "\\1" MIC_LCM_DEFAULT_URL "${_url_lines}")
if(NOT MIC_LCM_DEFAULT_URL MATCHES "^udpm://.*[?&]ttl=0(&|$)")
  message(FATAL_ERROR "lcm_types/channels.txt: the url must be udpm://...?ttl=0 (no packet may leave the host), got '${MIC_LCM_DEFAULT_URL}'")
endif()
file(CONFIGURE OUTPUT ${_gen}/cpp/mic_lcm_channels.h CONTENT
"// Generated from lcm_types/channels.txt by lcm_types/CMakeLists.txt. Do not edit.
#pragma once
namespace mic_lcm {
/// the project's default LCM URL (channels.txt 'url')
inline constexpr const char kDefaultUrl[] = \"${MIC_LCM_DEFAULT_URL}\";
namespace channels {
${_chan_body}}  // namespace channels
}  // namespace mic_lcm
")

# --- C++ -------------------------------------------------------------------
set(_cpp "")
set(_py ${_gen}/python/mic_lcm/__init__.py)
set(_java "")
foreach(n ${_names})
  list(APPEND _cpp ${_gen}/cpp/mic_lcm/${n}.hpp)
  list(APPEND _py ${_gen}/python/mic_lcm/${n}.py)
  list(APPEND _java ${_gen}/java/mic_lcm/${n}.java)
endforeach()
add_custom_command(OUTPUT ${_cpp}
  COMMAND ${_mic_lcm_gen} --cpp --cpp-std c++11 --cpp-hpath ${_gen}/cpp ${MIC_LCM_FILES}
  DEPENDS ${MIC_LCM_FILES} COMMENT "lcm-gen: C++ telemetry types" VERBATIM)
add_custom_target(mic_lcm_types_cpp_gen ALL DEPENDS ${_cpp})
add_library(mic_lcm_types_cpp INTERFACE)
add_dependencies(mic_lcm_types_cpp mic_lcm_types_cpp_gen)
# SYSTEM: generated code is not held to the project's -Werror warning set.
target_include_directories(mic_lcm_types_cpp SYSTEM INTERFACE ${_gen}/cpp)
target_link_libraries(mic_lcm_types_cpp INTERFACE lcm)

# --- Python ----------------------------------------------------------------
set(MIC_LCM_PYTHON_DIR ${_gen}/python CACHE INTERNAL "")
add_custom_command(OUTPUT ${_py}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${_gen}/python/mic_lcm
  COMMAND ${_mic_lcm_gen} --python --ppath ${_gen}/python ${MIC_LCM_FILES}
  DEPENDS ${MIC_LCM_FILES} COMMENT "lcm-gen: Python telemetry types" VERBATIM)
add_custom_target(mic_lcm_types_py ALL DEPENDS ${_py})

# --- Java: sources, classes, jar ---------------------------------------------
find_package(Java 11 COMPONENTS Development)
set(MIC_LCM_TYPES_JAR ${_gen}/mic_lcm_types.jar CACHE INTERNAL "")
if(Java_JAVAC_EXECUTABLE AND Java_JAR_EXECUTABLE)
  add_custom_command(OUTPUT ${MIC_LCM_TYPES_JAR}
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${_gen}/java ${_gen}/classes
    COMMAND ${_mic_lcm_gen} --java --jpath ${_gen}/java ${MIC_LCM_FILES}
    COMMAND ${Java_JAVAC_EXECUTABLE} -nowarn --release 11 -cp ${MIC_LCM_JAR} -d ${_gen}/classes ${_java}
    COMMAND ${Java_JAR_EXECUTABLE} cf ${MIC_LCM_TYPES_JAR} -C ${_gen}/classes .
    DEPENDS ${MIC_LCM_FILES} COMMENT "lcm-gen + javac: mic_lcm_types.jar" VERBATIM)
  add_custom_target(mic_lcm_types_jar ALL DEPENDS ${MIC_LCM_TYPES_JAR})
else()
  message(WARNING "lcm_types: no javac/jar found: mic_lcm_types.jar (lcm-spy decoding) "
    "is not built. Install the Debian package openjdk-17-jdk-headless (tools/apt-packages.txt).")
endif()
