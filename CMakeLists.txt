# The compiled core, hybrid_grasp._core (nanobind), built by scikit-build-core at `pip install`.
# Pinocchio, coal, Boost and Eigen come from the cmeel prefix of the `pin` wheel (and cmeel-eigen)
# installed in the build environment, ProxSuite's header-only ProxQP from the `proxsuite` wheel's
# headers in the same prefix (its CMake package is not imported: it asks for cereal, which the
# wheel does not ship, and the core needs none of its serialisation); at run time the extension
# finds the same libraries in the cmeel prefix next to it in site-packages.
cmake_minimum_required(VERSION 3.18)
project(hybrid_grasp_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(PREPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")

find_package(nanobind CONFIG REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED)
find_package(Boost CONFIG REQUIRED COMPONENTS serialization)
find_package(coal CONFIG REQUIRED)
# pinocchioConfig.cmake also asks for urdfdom, which the runtime wheels do not ship; the core uses
# none of the parsers, so only the targets are imported.
include("${CMEEL_PREFIX}/lib/cmake/pinocchio/pinocchioTargets.cmake")

nanobind_add_module(_core NOMINSIZE cpp/module.cpp cpp/bilateral_dynamics.cpp
                    cpp/closure_decomposition.cpp cpp/grasp_state.cpp cpp/qp_solver.cpp
                    cpp/control_step.cpp)
target_link_libraries(_core PRIVATE pinocchio::pinocchio_default)
target_compile_options(_core PRIVATE -O3 -Wall)
target_compile_definitions(_core PRIVATE PINOCCHIO_DISABLE_UNSUPPORTED_WARNINGS)
# site-packages/hybrid_grasp/_core*.so -> site-packages/cmeel.prefix/lib
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _core LIBRARY DESTINATION hybrid_grasp)
