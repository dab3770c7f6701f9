# am_runtime: the hand-written, non-symbolic C shared by every robot's controllers and plant.
add_library(am_runtime am_linalg.c am_integrate.c)
target_include_directories(am_runtime PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${AMGEN_GENERATED_DIR}/c)
set_target_properties(am_runtime PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                                            POSITION_INDEPENDENT_CODE ON)
if(AMGEN_FLOAT)
  target_compile_definitions(am_runtime PUBLIC AM_USE_FLOAT)
endif()
if(UNIX)
  target_link_libraries(am_runtime PUBLIC m)
endif()

# A firmware-style example of the whole cascade in C (needs the paper robot's generated code).
if(EXISTS ${AMGEN_GENERATED_DIR}/c/am_paper_control.c)
  add_executable(am_example_position_hold examples/position_hold.c)
  target_link_libraries(am_example_position_hold PRIVATE am_paper_control)
  set_target_properties(am_example_position_hold PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endif()
