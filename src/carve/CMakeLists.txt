stria_add_library(carve
  SRCS box_tree.cc carve.cc empty_scene.cc error_map.cc evaluate_model.cc projector_shadow.cc
  PUBLIC_LINK_LIBS stria_geometry stria_util Eigen3::Eigen opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc OpenMP::OpenMP_CXX)

stria_add_test(MODULE carve NAME carve_test SRCS carve_test.cc LINK_LIBS stria_carve)
stria_add_test(MODULE carve NAME evaluate_model_test SRCS evaluate_model_test.cc LINK_LIBS stria_carve)
