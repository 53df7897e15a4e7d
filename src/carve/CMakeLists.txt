stria_add_library(carve
  SRCS carve.cc evaluate_model.cc
  PUBLIC_LINK_LIBS stria_geometry stria_util Eigen3::Eigen opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc OpenMP::OpenMP_CXX)

stria_add_test(MODULE carve NAME carve_test SRCS carve_test.cc LINK_LIBS stria_carve)
