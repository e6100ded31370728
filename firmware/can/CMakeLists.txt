# The message database (mic.dbc) and the code generated from it at build time:
#   mic.h / mic.c      cantools generate_c_source --use-round (C codec)
#   mic_can_db.hpp     gen_db_header.py (E2E data IDs, cycle times, senders, signal ranges)
# Both land in the build directory; nothing generated is committed.
# MIC_DBC: the bus of the robot the build is for; default mic.dbc, the paper's robot (another
# robot's: python -m mic_sffr.plant dbc; make run builds it in <build>/robots/<layout> itself,
# mic_sffr/stack/robot_build.py).
set(MIC_DBC ${CMAKE_CURRENT_SOURCE_DIR}/mic.dbc CACHE FILEPATH "the bus message database")
set(MIC_CAN_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)

add_custom_command(
  OUTPUT ${MIC_CAN_GEN_DIR}/mic.h ${MIC_CAN_GEN_DIR}/mic.c
  COMMAND ${CMAKE_COMMAND} -E make_directory ${MIC_CAN_GEN_DIR}
  COMMAND ${Python3_EXECUTABLE} -m cantools generate_c_source --use-round
          --database-name mic -o ${MIC_CAN_GEN_DIR} ${MIC_DBC}
  DEPENDS ${MIC_DBC}
  COMMENT "cantools generate_c_source --use-round mic.dbc"
  VERBATIM)

add_custom_command(
  OUTPUT ${MIC_CAN_GEN_DIR}/mic_can_db.hpp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${MIC_CAN_GEN_DIR}
  COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/gen_db_header.py
          ${MIC_DBC} ${MIC_CAN_GEN_DIR}/mic_can_db.hpp
  DEPENDS ${MIC_DBC} ${CMAKE_CURRENT_SOURCE_DIR}/gen_db_header.py
  COMMENT "gen_db_header.py mic.dbc"
  VERBATIM)

# The generated C is cantools' code, not ours: it is compiled with a relaxed
# warning set (its shifts trip -Wconversion), project code stays strict.
add_library(mic_can_codec STATIC ${MIC_CAN_GEN_DIR}/mic.c ${MIC_CAN_GEN_DIR}/mic.h
                                 ${MIC_CAN_GEN_DIR}/mic_can_db.hpp)
target_include_directories(mic_can_codec PUBLIC ${MIC_CAN_GEN_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(mic_can_codec PRIVATE -Wall -Wextra -Werror)
set_target_properties(mic_can_codec PROPERTIES C_STANDARD 99 POSITION_INDEPENDENT_CODE ON)
