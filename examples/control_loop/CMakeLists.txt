# Builds the example against a generated library through its CMakeLists.txt:
#   cmake -S examples/control_loop -B build/example -DARM_DIR=path/to/generated/folder
# (absolute, or relative to this folder). The library target is named after the arm, found from
# the folder's <name>.mk; hybridgen_arm.h in the folder gives the names main.c uses.
# -DGAINS=path/to/gains.h (hybridgen tune's; absolute, or relative to this folder): main.c takes
# the file's gains instead of its own.
cmake_minimum_required(VERSION 3.13)
project(control_loop C)
set(ARM_DIR "${CMAKE_CURRENT_LIST_DIR}/../../generated/an_hollerbach_2r" CACHE PATH "generated folder of the arm")
get_filename_component(ARM_DIR "${ARM_DIR}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_LIST_DIR}")
file(GLOB ARM_MK "${ARM_DIR}/*.mk")
list(LENGTH ARM_MK ARM_MK_COUNT)
if(NOT ARM_MK_COUNT EQUAL 1 OR NOT EXISTS "${ARM_DIR}/CMakeLists.txt")
  message(FATAL_ERROR "ARM_DIR=${ARM_DIR} is not a generated folder (no single <name>.mk and CMakeLists.txt in it)")
endif()
get_filename_component(ARM_NAME "${ARM_MK}" NAME_WE)
add_subdirectory("${ARM_DIR}" "${ARM_NAME}")
add_executable(control_loop main.c)
set_target_properties(control_loop PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_link_libraries(control_loop PRIVATE "${ARM_NAME}")
set(GAINS "" CACHE FILEPATH "hybridgen tune's gains.h for main.c (empty: its own uniform gains)")
if(GAINS)
  get_filename_component(GAINS "${GAINS}" ABSOLUTE BASE_DIR "${CMAKE_CURRENT_LIST_DIR}")
  if(NOT EXISTS "${GAINS}")
    message(FATAL_ERROR "GAINS=${GAINS} is not a file")
  endif()
  target_compile_definitions(control_loop PRIVATE "HG_TUNED_GAINS_FILE=\"${GAINS}\"")
endif()
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(control_loop PRIVATE -O2 -Wall -Wextra -Wpedantic -Werror)
endif()
