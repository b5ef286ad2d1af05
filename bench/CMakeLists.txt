find_package(benchmark REQUIRED)   # libbenchmark-dev
file(GLOB LIEBEAM_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${LIEBEAM_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE liebeam::liebeam benchmark::benchmark)
  target_compile_options(${name} PRIVATE ${LIEBEAM_WARNINGS})
endforeach()
