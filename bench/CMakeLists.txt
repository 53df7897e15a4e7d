# Benchmarks (Google Benchmark). Each prints its throughput beside a reference measured in the same run
# (a memory-bandwidth roofline, or OpenCV's decoder). Run: build/tests/bench/<name> --benchmark_format=json
find_package(benchmark REQUIRED)

function(stria_add_benchmark NAME)
  add_executable(${NAME} ${NAME}.cc)
  target_link_libraries(${NAME} PRIVATE ${ARGN} benchmark::benchmark)
  stria_target_defaults(${NAME})
  stria_test_code_defaults(${NAME})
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
# Fusion against Open3D 0.16 (python3-open3d, run as open3d_tsdf.py from this folder).
stria_add_benchmark(fuse_bench stria_fuse_testing stria_fuse)
target_compile_definitions(fuse_bench PRIVATE STRIA_BENCH_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
if(STRIA_BUILD_TESTS)
  # The smoke run: a 0.15-scale rig and 1 mm voxels (the 0.4-scale default takes minutes).
  set_tests_properties(bench/fuse_bench PROPERTIES
      ENVIRONMENT "STRIA_FUSE_BENCH_RIG_SCALE=0.15;STRIA_FUSE_BENCH_VOXEL_MM=1")
endif()
