stria_add_library(decode
  SRCS code_filter.cc code_map.cc colour_stripe_decode.cc gray_decode.cc map_allocator.cc
  PUBLIC_LINK_LIBS stria_pattern stria_util opencv_core
  PRIVATE_LINK_LIBS Eigen3::Eigen OpenMP::OpenMP_CXX)
# The decoder never reads floating-point exception flags; without this, GCC will not if-convert (and so not
# vectorise) loops that convert integers to floats or divide under a condition. Results are unchanged.
target_compile_options(stria_decode PRIVATE -fno-trapping-math)

stria_add_test(MODULE decode NAME gray_decode_test SRCS gray_decode_test.cc
  LINK_LIBS stria_decode stria_sim opencv_imgproc opencv_structured_light)
stria_add_test(MODULE decode NAME code_filter_test SRCS code_filter_test.cc LINK_LIBS stria_decode)
stria_add_test(MODULE decode NAME colour_stripe_decode_test SRCS colour_stripe_decode_test.cc
  LINK_LIBS stria_decode stria_sim)
