# Benchmarks (Google Benchmark). Each prints its throughput beside a reference measured in the same run
# (a memory-bandwidth roofline, or OpenCV's decoder). Run: build/tests/bench/<name> --benchmark_format=json
find_package(benchmark REQUIRED)

function(stria_add_benchmark NAME)
  add_executable(${NAME} ${NAME}.cc)
  target_link_libraries(${NAME} PRIVATE ${ARGN} benchmark::benchmark)
  stria_target_defaults(${NAME})
  # A smoke run in the test suite keeps every benchmark working; it measures nothing worth reading.
  if(STRIA_BUILD_TESTS)
    add_test(NAME bench/${NAME} COMMAND ${NAME} --benchmark_min_time=0.01)
  endif()
endfunction()

stria_add_benchmark(gray_decode_bench stria_decode opencv_structured_light OpenMP::OpenMP_CXX)
stria_add_benchmark(triangulate_bench stria_triangulate)
stria_add_benchmark(sim_render_bench stria_sim)
stria_add_benchmark(colour_stripe_bench stria_triangulate stria_sim OpenMP::OpenMP_CXX)
stria_add_benchmark(carve_bench stria_carve stria_sim)
