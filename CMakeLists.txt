# Builds the generated C code of every robot (and, for the tests, a C ABI over the header-only
# C++/Eigen code). Usage:
#   cmake -S . -B build/cmake && cmake --build build/cmake
# Options: -DAMGEN_FLOAT=ON (single precision), -DBUILD_SHARED_LIBS=ON (shared libraries, as the
# Python tests load them), -DAMGEN_GENERATED_DIR=<tree> (another generated tree than generated/).
cmake_minimum_required(VERSION 3.16)
project(amgen LANGUAGES C CXX)

option(AMGEN_FLOAT "Compile in single precision (-DAM_USE_FLOAT)" OFF)
option(AMGEN_WERROR "Warnings are errors" ON)
option(AMGEN_EIGEN_BINDINGS "Build the C ABI over the C++/Eigen headers (tests)" ON)
set(AMGEN_GENERATED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/generated" CACHE PATH "The generated tree to build")

if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-Wall -Wextra -Wpedantic -Wconversion -Wshadow)
  if(AMGEN_WERROR)
    add_compile_options(-Werror)
  endif()
endif()

add_subdirectory(c_runtime)
add_subdirectory(${AMGEN_GENERATED_DIR} generated)

if(AMGEN_EIGEN_BINDINGS)
  add_subdirectory(tests/native)
endif()
