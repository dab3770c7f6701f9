# A C ABI over each robot's header-only C++/Eigen code, so that the Python tests can load it with
# ctypes and compare it with the other backends. Not part of the product.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
foreach(robot IN LISTS AMGEN_ROBOTS)
  add_library(am_${robot}_eigen SHARED eigen_binding.cpp)
  target_include_directories(am_${robot}_eigen PRIVATE ${AMGEN_GENERATED_DIR}/cpp)
  target_compile_definitions(am_${robot}_eigen PRIVATE AM_ROBOT_HEADER="am_${robot}.hpp" AM_ROBOT=${robot})
  target_link_libraries(am_${robot}_eigen PRIVATE Eigen3::Eigen)
  set_target_properties(am_${robot}_eigen PROPERTIES CXX_STANDARD 14 CXX_STANDARD_REQUIRED ON)
endforeach()
