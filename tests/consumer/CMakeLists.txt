# A downstream project: uses liebeam only through its installed package.
# Configured, built and run by the `packaging` test (tests/scripts/packaging_check.cmake)
# with CMAKE_PREFIX_PATH pointing at a fresh `cmake --install` of the build.
cmake_minimum_required(VERSION 3.25)
project(liebeam_consumer LANGUAGES CXX)

find_package(liebeam REQUIRED)
message(STATUS "liebeam ${liebeam_VERSION} from ${liebeam_DIR}")

# Every top-level public header must compile with only the
# package's usage requirements: one generated translation unit includes
# them all.
get_target_property(_inc liebeam::liebeam INTERFACE_INCLUDE_DIRECTORIES)
set(_all_headers_src "")
foreach(dir ${_inc})
  file(GLOB _headers RELATIVE ${dir} ${dir}/liebeam/*.hpp)
  foreach(h ${_headers})
    string(APPEND _all_headers_src "#include <${h}>\n")
  endforeach()
endforeach()
if(_all_headers_src STREQUAL "")
  message(FATAL_ERROR "no liebeam headers found in ${_inc}")
endif()
string(APPEND _all_headers_src "int liebeam_consumer_all_headers() { return 0; }\n")
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/all_headers.cpp
     CONTENT "${_all_headers_src}" @ONLY)

add_executable(liebeam_consumer main.cpp ${CMAKE_CURRENT_BINARY_DIR}/all_headers.cpp)
target_link_libraries(liebeam_consumer PRIVATE liebeam::liebeam)
target_compile_features(liebeam_consumer PRIVATE cxx_std_20)
target_compile_options(liebeam_consumer PRIVATE -Wall -Wextra -Wpedantic)
