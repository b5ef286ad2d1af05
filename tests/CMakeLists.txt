find_package(GTest REQUIRED)   # libgtest-dev
include(GoogleTest)

# Shared test helpers (random poses/twists with a printed seed, matchers).
add_library(liebeam_testing INTERFACE)
target_include_directories(liebeam_testing INTERFACE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR})
target_link_libraries(liebeam_testing INTERFACE liebeam::liebeam GTest::gtest GTest::gtest_main)

# The string validations' heavy helpers (the matrix pencil's Eigen SVD,
# eigen- and QR solvers; the string's set-up and run loop), compiled once
# instead of in every test that includes them.
add_library(liebeam_test_support STATIC testing/signal.cpp testing/nonlinear_string.cpp
            testing/string_validation.cpp)
target_include_directories(liebeam_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(liebeam_test_support PUBLIC liebeam::liebeam)
target_compile_options(liebeam_test_support PRIVATE ${LIEBEAM_WARNINGS})

# One executable per *_test.cpp. Files named *_long_test.cpp get the ctest
# label "long" (excluded from the default run: ctest -LE long).
file(GLOB LIEBEAM_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src ${LIEBEAM_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE liebeam_testing)
  target_compile_options(${name} PRIVATE ${LIEBEAM_WARNINGS})
  if(name MATCHES "_long_test$")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS long TIMEOUT 5400)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit TIMEOUT 900)
  endif()
endforeach()

foreach(name string_validation_test string_validation_long_test second_order_test volterra_test
             volterra_long_test)
  target_link_libraries(${name} PRIVATE liebeam_test_support)
endforeach()

# CLI tests (shell-driven) and the packaging test live in their own files.
file(GLOB LIEBEAM_TEST_CMAKE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${LIEBEAM_TEST_CMAKE})
  include(${f})
endforeach()

# Tests of the threaded element loops skip themselves when the library is serial.
if(OpenMP_CXX_FOUND)
  target_compile_definitions(liebeam_testing INTERFACE LIEBEAM_TEST_OPENMP=1)
endif()
