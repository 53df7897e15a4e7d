stria_add_library(pattern
  SRCS charuco_layout.cc colour_stripes.cc gray_code.cc pattern_sequence.cc
  PUBLIC_LINK_LIBS stria_util opencv_core
  PRIVATE_LINK_LIBS opencv_aruco)

stria_add_test(MODULE pattern NAME gray_code_test SRCS gray_code_test.cc
  LINK_LIBS stria_pattern opencv_structured_light)
stria_add_test(MODULE pattern NAME colour_stripes_test SRCS colour_stripes_test.cc LINK_LIBS stria_pattern)
