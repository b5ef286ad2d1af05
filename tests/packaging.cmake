# Packaging test (ctest label `packaging`): installs the current build tree
# into a prefix inside the build directory, then configures, builds and runs
# tests/consumer against it with find_package(liebeam). See
# tests/scripts/packaging_check.cmake for the steps (kept out of tests/*.cmake,
# which tests/CMakeLists.txt includes).
if(CMAKE_CONFIGURATION_TYPES)
  set(_liebeam_pkg_config "$<CONFIG>")
else()
  set(_liebeam_pkg_config "${CMAKE_BUILD_TYPE}")
endif()
add_test(NAME packaging
  COMMAND ${CMAKE_COMMAND}
    -DLIEBEAM_BUILD_DIR=${PROJECT_BINARY_DIR}
    -DLIEBEAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/packaging
    -DCONFIG=${_liebeam_pkg_config}
    "-DGENERATOR=${CMAKE_GENERATOR}"
    -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
    "-DPYTHON=$<$<TARGET_EXISTS:liebeam_python>:${Python_EXECUTABLE}>"
    -P ${CMAKE_CURRENT_SOURCE_DIR}/scripts/packaging_check.cmake)
# COST: start it early in a parallel run (it takes ~30 s, mostly compiling).
set_tests_properties(packaging PROPERTIES LABELS packaging TIMEOUT 900 COST 1000)
unset(_liebeam_pkg_config)
