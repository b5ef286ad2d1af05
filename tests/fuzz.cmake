# The mutation fuzzer of the input path (tests/config_fuzz.cpp), label fuzz:
# 10 000 cases with a fixed seed in every run of the fast suite. A failure
# prints the case; `build/tests/liebeam_config_fuzz --case K` replays it.
add_executable(liebeam_config_fuzz ${CMAKE_CURRENT_SOURCE_DIR}/config_fuzz.cpp)
target_link_libraries(liebeam_config_fuzz PRIVATE liebeam::liebeam)
target_compile_options(liebeam_config_fuzz PRIVATE ${LIEBEAM_WARNINGS})
# Sanitized (about 6× slower): 3000 cases, the plain build runs the 10 000.
set(_fuzz_cases 10000)
if(LIEBEAM_SANITIZE)
  set(_fuzz_cases 3000)
endif()
add_test(NAME fuzz.config COMMAND liebeam_config_fuzz --cases ${_fuzz_cases})
set_tests_properties(fuzz.config PROPERTIES LABELS fuzz TIMEOUT 600)
