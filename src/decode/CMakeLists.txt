stria_add_library(decode
  SRCS code_map.cc gray_decode.cc
  PUBLIC_LINK_LIBS stria_pattern stria_util opencv_core
  PRIVATE_LINK_LIBS OpenMP::OpenMP_CXX)

stria_add_test(MODULE decode NAME gray_decode_test SRCS gray_decode_test.cc LINK_LIBS stria_decode stria_sim)
