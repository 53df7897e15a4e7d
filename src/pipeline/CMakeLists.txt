stria_add_library(pipeline
  SRCS evaluate.cc import.cc previews.cc reconstruct.cc
  PUBLIC_LINK_LIBS stria_triangulate stria_decode stria_sim stria_capture stria_geometry stria_util
  PRIVATE_LINK_LIBS opencv_imgproc)

stria_add_test(MODULE pipeline NAME reconstruct_test SRCS reconstruct_test.cc LINK_LIBS stria_pipeline)
