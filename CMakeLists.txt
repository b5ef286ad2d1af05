cmake_minimum_required(VERSION 3.25)
project(liebeam VERSION 0.1.0 DESCRIPTION "Geometrically exact beams and strings on SE(3)" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(LIEBEAM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LIEBEAM_BUILD_BENCH "Build the Google Benchmark binaries" ON)
option(LIEBEAM_BUILD_CLI "Build the liebeam command-line tool" ON)
# Sanitizers for every target, e.g. "address,undefined" (./dev test-sanitize,
# .ci/run): any report aborts the test that made it.
set(LIEBEAM_SANITIZE "" CACHE STRING "Sanitizers (-fsanitize=…) for every target; empty: none")
if(LIEBEAM_SANITIZE)
  add_compile_options(-fsanitize=${LIEBEAM_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${LIEBEAM_SANITIZE})
endif()

include(GNUInstallDirs)

# Dependencies: Debian packages only, nothing downloaded.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)   # libeigen3-dev
find_package(Ceres 2.1 REQUIRED)              # libceres-dev
find_package(tomlplusplus 3 REQUIRED)         # libtomlplusplus-dev
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
find_package(SndFile 1.0.28 REQUIRED)         # libsndfile1-dev (WAV output; cmake/FindSndFile.cmake)
find_package(OpenMP COMPONENTS CXX)           # g++'s libgomp: element loops across threads (optional)

set(LIEBEAM_WARNINGS -Wall -Wextra -Wpedantic)

# ---------------------------------------------------------------- library
file(GLOB LIEBEAM_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
file(GLOB LIEBEAM_INTEGRATOR_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/integrators/*.cpp)
add_library(liebeam ${LIEBEAM_CORE_SOURCES} ${LIEBEAM_INTEGRATOR_SOURCES})
add_library(liebeam::liebeam ALIAS liebeam)

# Built-in example configs (`liebeam example NAME`): examples/<name>.toml,
# embedded at build time, listed in the order `liebeam example --list` prints.
set(LIEBEAM_EXAMPLES flying-beam pinned-pendulum cantilever roll-up bend45 flying-spaghetti
    flying-spaghetti-3d right-angle steel-wire steel-string piano-c4 guitar-string pitch-glide)
file(GLOB _example_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/examples/*.toml)
set(_example_names "")
foreach(f ${_example_files})
  get_filename_component(n ${f} NAME_WE)
  list(APPEND _example_names ${n})
endforeach()
set(_listed ${LIEBEAM_EXAMPLES})
list(SORT _listed)
list(SORT _example_names)
if(NOT _listed STREQUAL _example_names)
  message(FATAL_ERROR "examples/*.toml (${_example_names}) and LIEBEAM_EXAMPLES (${_listed}) "
                      "differ: list every example file, in order, in LIEBEAM_EXAMPLES")
endif()
set(_examples_inc ${PROJECT_BINARY_DIR}/generated/liebeam_examples.inc)
string(REPLACE ";" "," _example_arg "${LIEBEAM_EXAMPLES}")
add_custom_command(OUTPUT ${_examples_inc}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_examples_inc} -DDIR=${PROJECT_SOURCE_DIR}/examples
          -DNAMES=${_example_arg} -P ${PROJECT_SOURCE_DIR}/cmake/embed_examples.cmake
  DEPENDS ${_example_files} ${PROJECT_SOURCE_DIR}/cmake/embed_examples.cmake
  COMMENT "Embedding examples/*.toml"
  VERBATIM)
target_sources(liebeam PRIVATE ${_examples_inc})
install(FILES ${_example_files} DESTINATION ${CMAKE_INSTALL_DATADIR}/liebeam/examples)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/examples/sweeps DESTINATION ${CMAKE_INSTALL_DATADIR}/liebeam/examples)
target_include_directories(liebeam
  PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE
    ${PROJECT_SOURCE_DIR}
    ${PROJECT_BINARY_DIR}/generated)
# Ceres is PUBLIC: two public headers need it, discrete_lagrangian.hpp (the
# generic stepper solves with Ceres) and autodiff.hpp (ceres::Jet).
target_link_libraries(liebeam
  PUBLIC Eigen3::Eigen Ceres::ceres
  PRIVATE tomlplusplus::tomlplusplus SndFile::sndfile)
if(OpenMP_CXX_FOUND)
  target_link_libraries(liebeam PRIVATE OpenMP::OpenMP_CXX)
  # Threads only where liebeam asks for them (the coupled schemes' element
  # loops, IntegratorOptions::threads): with _OPENMP defined Eigen would
  # also split every large dense product across all cores (the static
  # solver's), and on a busy machine its spinning threads doubled the CPU
  # time of a plucked string's set-up.
  target_compile_definitions(liebeam PRIVATE EIGEN_DONT_PARALLELIZE)
  set(LIEBEAM_OPENMP_DEPENDENCY "find_dependency(OpenMP COMPONENTS CXX)")
else()
  set(LIEBEAM_OPENMP_DEPENDENCY "")
endif()
target_compile_features(liebeam PUBLIC cxx_std_20)
target_compile_options(liebeam PRIVATE ${LIEBEAM_WARNINGS})
set_target_properties(liebeam PROPERTIES POSITION_INDEPENDENT_CODE ON
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

configure_file(${PROJECT_SOURCE_DIR}/cmake/version.hpp.in
               ${PROJECT_BINARY_DIR}/include/liebeam/version.hpp @ONLY)

# ---------------------------------------------------------------- CLI
if(LIEBEAM_BUILD_CLI)
  find_package(CLI11 2 REQUIRED)              # libcli11-dev
  file(GLOB LIEBEAM_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/cli/*.cpp)
  add_executable(liebeam_cli ${LIEBEAM_CLI_SOURCES})
  set_target_properties(liebeam_cli PROPERTIES OUTPUT_NAME liebeam)
  target_include_directories(liebeam_cli PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(liebeam_cli PRIVATE liebeam::liebeam CLI11::CLI11 tomlplusplus::tomlplusplus)
  target_compile_options(liebeam_cli PRIVATE ${LIEBEAM_WARNINGS})
  # `liebeam sweep` under mpirun hands cases to MPI ranks (OpenMPI from Debian:
  # libopenmpi-dev, openmpi-bin); without MPI it runs them on this machine.
  option(LIEBEAM_WITH_MPI "Build liebeam sweep's MPI mode when MPI is found" ON)
  if(LIEBEAM_WITH_MPI)
    find_package(MPI COMPONENTS CXX)  # the C API, through the C++ component (no C language enabled)
    if(MPI_CXX_FOUND)
      target_link_libraries(liebeam_cli PRIVATE MPI::MPI_CXX)
      target_compile_definitions(liebeam_cli PRIVATE LIEBEAM_HAVE_MPI)
      set(LIEBEAM_MPIEXEC ${MPIEXEC_EXECUTABLE})
    endif()
  endif()
  install(TARGETS liebeam_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# ---------------------------------------------------------------- Python module
# `import liebeam` (python/): pybind11-dev and python3-dev, for Debian's
# python3 (/usr/bin/python3, whose python3-numpy and python3-pytest the
# tests use). Built when both are found; LIEBEAM_BUILD_PYTHON=OFF skips it.
option(LIEBEAM_BUILD_PYTHON "Build the Python module (needs pybind11)" ON)
if(LIEBEAM_BUILD_PYTHON)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)  # not a python3 earlier on PATH (pyenv, venv)
  endif()
  # Python's headers first: pybind11's own search makes them REQUIRED, so
  # that pybind11-dev without python3-dev would fail the configure.
  find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
  if(Python_Development.Module_FOUND)
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 2.6 CONFIG QUIET)
  endif()
  if(NOT Python_Development.Module_FOUND)
    message(STATUS "liebeam: no Python headers (Debian python3-dev) for ${Python_EXECUTABLE}: the Python module is not built")
  elseif(pybind11_FOUND)
    # NO_EXTRAS: no link-time optimisation (its serial-LTRANS note is not a
    # warning we keep) and no stripping.
    pybind11_add_module(liebeam_python NO_EXTRAS ${PROJECT_SOURCE_DIR}/python/liebeam_module.cpp)
    set_target_properties(liebeam_python PROPERTIES OUTPUT_NAME liebeam
      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
    target_link_libraries(liebeam_python PRIVATE liebeam::liebeam)
    target_compile_options(liebeam_python PRIVATE ${LIEBEAM_WARNINGS})
    set(LIEBEAM_PYTHON_DIR ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)
    install(TARGETS liebeam_python LIBRARY DESTINATION ${LIEBEAM_PYTHON_DIR})
    message(STATUS "liebeam: Python module for ${Python_EXECUTABLE} (import from ${PROJECT_BINARY_DIR}/python)")
    if(LIEBEAM_BUILD_TESTS)
      enable_testing()
      # pytest (Debian python3-pytest) on python/tests against the module of this build.
      add_test(NAME python.bindings
               COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/python/tests)
      set_tests_properties(python.bindings PROPERTIES LABELS "unit;python"
        ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;LIEBEAM_SOURCE_DIR=${PROJECT_SOURCE_DIR};MPLBACKEND=Agg;TMPDIR=${PROJECT_BINARY_DIR}")
    endif()
  else()
    message(STATUS "liebeam: no pybind11 (Debian pybind11-dev): the Python module is not built")
  endif()
endif()

# ---------------------------------------------------------------- install + package config
include(CMakePackageConfigHelpers)
install(TARGETS liebeam EXPORT liebeamTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/liebeam DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp")
install(FILES ${PROJECT_BINARY_DIR}/include/liebeam/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/liebeam)
install(EXPORT liebeamTargets NAMESPACE liebeam::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liebeam)
configure_package_config_file(cmake/liebeamConfig.cmake.in
  ${PROJECT_BINARY_DIR}/liebeamConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liebeam)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/liebeamConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/liebeamConfig.cmake
              ${PROJECT_BINARY_DIR}/liebeamConfigVersion.cmake
              ${PROJECT_SOURCE_DIR}/cmake/FindSndFile.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/liebeam)

# ---------------------------------------------------------------- tests, benchmarks
if(LIEBEAM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LIEBEAM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
