# cmake -P script behind the `packaging` test (tests/packaging.cmake).
#
#   1. cmake --install LIEBEAM_BUILD_DIR into WORK_DIR/prefix
#   2. every public header (include/liebeam/**) and the generated version.hpp
#      must be in the prefix
#   3. configure + build tests/consumer with CMAKE_PREFIX_PATH=WORK_DIR/prefix
#      (find_package(liebeam REQUIRED), link liebeam::liebeam)
#   4. run the consumer; it checks momentum conservation on a free beam
#   5. with PYTHON: import the installed Python module and step a beam
#
# Inputs (-D): LIEBEAM_BUILD_DIR, LIEBEAM_SOURCE_DIR, WORK_DIR, CONFIG,
# GENERATOR, CXX_COMPILER, PYTHON (empty: no Python module).
cmake_minimum_required(VERSION 3.25)

foreach(var LIEBEAM_BUILD_DIR LIEBEAM_SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${var} OR "${${var}}" STREQUAL "")
    message(FATAL_ERROR "packaging_check: -D${var}=... is required")
  endif()
endforeach()
if(NOT CONFIG)
  set(CONFIG Release)
endif()

set(prefix ${WORK_DIR}/prefix)
set(consumer_build ${WORK_DIR}/consumer-build)
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})

# Runs a command, echoes it, fails the test with its output on error.
function(run_step what)
  message(STATUS "packaging: ${what}")
  execute_process(COMMAND ${ARGN}
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    list(JOIN ARGN " " cmdline)
    message(FATAL_ERROR "packaging: ${what} failed (exit ${rc})\n"
      "command: ${cmdline}\n--- stdout\n${out}\n--- stderr\n${err}")
  endif()
  set(step_output "${out}" PARENT_SCOPE)
endfunction()

# 1. install
run_step("cmake --install into ${prefix}"
  ${CMAKE_COMMAND} --install ${LIEBEAM_BUILD_DIR} --prefix ${prefix} --config ${CONFIG})

# 2. headers
file(GLOB_RECURSE public_headers RELATIVE ${LIEBEAM_SOURCE_DIR}/include
     ${LIEBEAM_SOURCE_DIR}/include/liebeam/*.hpp)
list(APPEND public_headers liebeam/version.hpp)
set(missing "")
foreach(h ${public_headers})
  if(NOT EXISTS ${prefix}/include/${h})
    list(APPEND missing ${h})
  endif()
endforeach()
if(missing)
  message(FATAL_ERROR "packaging: headers not installed under ${prefix}/include: ${missing}")
endif()
list(LENGTH public_headers n_headers)
message(STATUS "packaging: ${n_headers} public headers installed")

# The installed package must not point back into the source or build tree.
file(GLOB_RECURSE cmake_files ${prefix}/*.cmake)
foreach(f ${cmake_files})
  file(READ ${f} text)
  foreach(tree ${LIEBEAM_SOURCE_DIR} ${LIEBEAM_BUILD_DIR})
    string(FIND "${text}" "${tree}/" pos)
    if(NOT pos EQUAL -1)
      message(FATAL_ERROR "packaging: ${f} refers to ${tree}")
    endif()
  endforeach()
endforeach()

# 3. consumer: configure + build against the prefix only
set(configure_args -S ${LIEBEAM_SOURCE_DIR}/tests/consumer -B ${consumer_build}
    -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_BUILD_TYPE=${CONFIG})
if(GENERATOR)
  list(APPEND configure_args -G ${GENERATOR})
endif()
if(CXX_COMPILER)
  list(APPEND configure_args -DCMAKE_CXX_COMPILER=${CXX_COMPILER})
endif()
run_step("configure tests/consumer" ${CMAKE_COMMAND} ${configure_args})
# It must have found the package just installed, not some other copy.
file(STRINGS ${consumer_build}/CMakeCache.txt found_dir REGEX "^liebeam_DIR:")
string(REGEX REPLACE "^liebeam_DIR:[A-Z]+=" "" found_dir "${found_dir}")
file(REAL_PATH "${found_dir}" found_dir)
file(REAL_PATH "${prefix}" real_prefix)
string(FIND "${found_dir}" "${real_prefix}/" pos)
if(NOT pos EQUAL 0)
  message(FATAL_ERROR "packaging: consumer found liebeam in '${found_dir}', not under ${prefix}")
endif()
run_step("build tests/consumer"
  ${CMAKE_COMMAND} --build ${consumer_build} --config ${CONFIG} --parallel 2)

# 4. run
find_program(consumer NAMES liebeam_consumer
  PATHS ${consumer_build} ${consumer_build}/${CONFIG} NO_DEFAULT_PATH REQUIRED)
run_step("run ${consumer}" ${consumer})
message(STATUS "packaging: consumer says: ${step_output}")

# 5. the Python module from the prefix (when this build made one): PYTHON is
#    the interpreter it was built for. (No ';' in the code: CMake would split
#    the argument there.)
if(PYTHON)
  file(GLOB python_module ${prefix}/lib*/python3/dist-packages/liebeam*.so)
  if(NOT python_module)
    message(FATAL_ERROR "packaging: the Python module is not under ${prefix}/lib*/python3/dist-packages")
  endif()
  get_filename_component(python_dir "${python_module}" DIRECTORY)
  run_step("import liebeam from ${python_dir}"
    ${CMAKE_COMMAND} -E env PYTHONPATH=${python_dir} ${PYTHON} -c
    "import liebeam\ni = liebeam.make_integrator(liebeam.load_config(liebeam.example('flying-beam')))\ni.step(10)\nprint('python:', liebeam.__file__, i.steps, 'steps')")
  message(STATUS "packaging: ${step_output}")
endif()
