stria_add_library(sim
  SRCS board_session.cc bvh.cc charuco_scene.cc ground_truth.cc scenes.cc sim_rig.cc turntable.cc
  PUBLIC_LINK_LIBS stria_capture stria_geometry stria_pattern stria_util opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc opencv_imgcodecs yaml-cpp OpenMP::OpenMP_CXX)

stria_add_test(MODULE sim NAME sim_rig_test SRCS sim_rig_test.cc LINK_LIBS stria_sim)
stria_add_test(MODULE sim NAME sim_colour_test SRCS sim_colour_test.cc LINK_LIBS stria_sim)
stria_add_test(MODULE sim NAME turntable_test SRCS turntable_test.cc LINK_LIBS stria_sim)
stria_add_test(MODULE sim NAME board_session_test SRCS board_session_test.cc LINK_LIBS stria_sim)
