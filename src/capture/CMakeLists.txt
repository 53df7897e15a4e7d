stria_add_library(capture
  SRCS camera.cc session.cc
  PUBLIC_LINK_LIBS stria_pattern stria_util opencv_core
  PRIVATE_LINK_LIBS yaml-cpp)

stria_add_test(MODULE capture NAME session_test SRCS session_test.cc LINK_LIBS stria_capture opencv_imgcodecs)
