stria_add_library(triangulate
  SRCS colour_edges.cc triangulate.cc point_cloud.cc
  PUBLIC_LINK_LIBS stria_decode stria_geometry stria_util opencv_core
  PRIVATE_LINK_LIBS OpenMP::OpenMP_CXX)

stria_add_test(MODULE triangulate NAME triangulate_test SRCS triangulate_test.cc
  LINK_LIBS stria_triangulate)
stria_add_test(MODULE triangulate NAME colour_edges_test SRCS colour_edges_test.cc
  LINK_LIBS stria_triangulate stria_sim)
