# Builds the C runtime and the generated C of every bundled robot, plus the firmware-style
# example. Usage:
#   cmake -S . -B build/cmake && cmake --build build/cmake
# Options: -DAMGEN_FLOAT=ON (single precision), -DBUILD_SHARED_LIBS=ON (shared libraries),
# -DAMGEN_GENERATED_DIR=<tree> (another generated tree than generated/).
# (amgen itself builds generated code with the project in templates/cmake/runtime.cmake.j2.)
cmake_minimum_required(VERSION 3.16)
project(amgen LANGUAGES C)

option(AMGEN_FLOAT "Compile in single precision (-DAM_USE_FLOAT)" OFF)
option(AMGEN_WERROR "Warnings are errors" ON)
set(AMGEN_GENERATED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/generated" CACHE PATH "The generated tree to build")

if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-Wall -Wextra -Wpedantic -Wconversion -Wshadow)
  if(AMGEN_WERROR)
    add_compile_options(-Werror)
  endif()
endif()

add_subdirectory(c_runtime)
add_subdirectory(${AMGEN_GENERATED_DIR} generated)

# A firmware-style example of the whole cascade in C (needs the paper robot's generated code).
if(EXISTS ${AMGEN_GENERATED_DIR}/c/am_paper_control.c)
  add_executable(am_example_position_hold examples/position_hold.c)
  target_link_libraries(am_example_position_hold PRIVATE am_paper_control)
  set_target_properties(am_example_position_hold PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON
                                                            C_EXTENSIONS OFF)
endif()
