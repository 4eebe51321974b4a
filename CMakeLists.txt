# The compiled core of projctl: a C++ library against Pinocchio and Eigen (libprojctl_core,
# with its headers and a CMake config for C++ control loops) and its Python module
# projctl._core (nanobind). Built by scikit-build-core at `pip install`, against the `pin`
# wheel pinned in pyproject.toml's build requirements (the same version the install brings).
cmake_minimum_required(VERSION 3.18...3.31)
# The version is pyproject.toml's, the one source: scikit-build-core hands it over; a plain
# CMake build reads it from there.
if(DEFINED SKBUILD_PROJECT_VERSION)
  set(PROJCTL_VERSION ${SKBUILD_PROJECT_VERSION})
else()
  file(STRINGS ${CMAKE_CURRENT_SOURCE_DIR}/pyproject.toml _projctl_version REGEX "^version = ")
  string(REGEX REPLACE "^version = \"([0-9.]+)\".*" "\\1" PROJCTL_VERSION "${_projctl_version}")
endif()
project(projctl VERSION ${PROJCTL_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# Pinocchio and its dependencies come as cmeel wheels: their CMake configs lie under the
# cmeel prefix of the build environment's site-packages.
execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake OUTPUT_VARIABLE CMEEL_PREFIX
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE cmeel_rc)
if(NOT cmeel_rc EQUAL 0)
  message(FATAL_ERROR "projctl: `python -m cmeel cmake` failed; the build needs the pin wheel (pyproject.toml)")
endif()
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(pinocchio REQUIRED CONFIG)
# eiquadprog (the stack-of-tasks' Goldfarb-Idnani dual active-set QP solver, from its cmeel
# wheel) solves the allocations' QPs and LPs. The installed headers do not expose it (Allocator
# keeps it behind a pimpl); libprojctl_core links its shared library.
find_package(eiquadprog REQUIRED CONFIG)

execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir OUTPUT_VARIABLE nanobind_ROOT
                OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)

# Everything lands inside the Python package: site-packages/projctl/{_core, lib, include}.
set(PROJCTL_DEST projctl)

add_library(projctl_core SHARED
  cpp/src/linalg.cpp
  cpp/src/allocation.cpp
  cpp/src/contact.cpp
  cpp/src/evaluator.cpp
  cpp/src/model_io.cpp
  cpp/src/law.cpp
  cpp/src/laws/paper.cpp
  cpp/src/laws/consistent.cpp
  cpp/src/laws/setpoint.cpp
  cpp/src/dynamics.cpp
  cpp/src/controller.cpp
  cpp/src/description.cpp)
add_library(projctl::core ALIAS projctl_core)
target_include_directories(projctl_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpp/src)
target_include_directories(projctl_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
                                               $<INSTALL_INTERFACE:${PROJCTL_DEST}/include>)
target_link_libraries(projctl_core PUBLIC pinocchio::pinocchio_default PRIVATE eiquadprog::eiquadprog)
# -fno-math-errno: sqrt and friends inline (no errno to set); the results are unchanged.
# -fopenmp-simd: the `omp simd` loops of the small kernels (Jacobi sweeps, LU, QR) vectorize
# their sums (no OpenMP runtime is linked).
target_compile_options(projctl_core PRIVATE -Wall -Wextra -fno-math-errno -fopenmp-simd)
set_target_properties(projctl_core PROPERTIES EXPORT_NAME core
  # installed in site-packages/projctl/lib; Pinocchio's libraries in site-packages/cmeel.prefix/lib
  INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")

nanobind_add_module(_core NB_STATIC cpp/python/module.cpp cpp/python/allocation.cpp cpp/python/controller.cpp
                    cpp/python/contact.cpp)
target_link_libraries(_core PRIVATE projctl_core)
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/lib;$ORIGIN/../cmeel.prefix/lib")

install(TARGETS _core LIBRARY DESTINATION ${PROJCTL_DEST})
install(TARGETS projctl_core EXPORT projctlTargets LIBRARY DESTINATION ${PROJCTL_DEST}/lib)
install(DIRECTORY cpp/include/ DESTINATION ${PROJCTL_DEST}/include)
install(EXPORT projctlTargets NAMESPACE projctl:: DESTINATION ${PROJCTL_DEST}/lib/cmake/projctl)
include(CMakePackageConfigHelpers)
configure_package_config_file(cpp/cmake/projctlConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/projctlConfig.cmake
                              INSTALL_DESTINATION ${PROJCTL_DEST}/lib/cmake/projctl)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/projctlConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/projctlConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/projctlConfigVersion.cmake
        DESTINATION ${PROJCTL_DEST}/lib/cmake/projctl)
install(FILES cpp/examples/track.cpp cpp/examples/CMakeLists.txt DESTINATION ${PROJCTL_DEST}/examples/cpp)
