# Builds the example against the generated library through its CMakeLists.txt fragment.
cmake_minimum_required(VERSION 3.13)
project(control_loop C)
add_subdirectory(../../generated/an_hollerbach_2r an_hollerbach_2r)
add_executable(control_loop main.c)
set_target_properties(control_loop PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_link_libraries(control_loop PRIVATE an_hollerbach_2r)
