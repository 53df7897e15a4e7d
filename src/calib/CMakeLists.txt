find_package(Ceres REQUIRED)

stria_add_library(calib
  SRCS board_detect.cc calibrate.cc calibrate_session.cc
  PUBLIC_LINK_LIBS stria_capture stria_decode stria_geometry stria_pattern stria_util opencv_core Eigen3::Eigen
  PRIVATE_LINK_LIBS opencv_imgproc opencv_calib3d Ceres::ceres)

stria_add_test(MODULE calib NAME calibrate_test SRCS calibrate_test.cc LINK_LIBS stria_calib stria_sim)
stria_add_test(MODULE calib NAME calibrate_session_test SRCS calibrate_session_test.cc LINK_LIBS stria_calib stria_sim)
stria_add_test(MODULE calib NAME kamino_calib_test SRCS kamino_calib_test.cc LINK_LIBS stria_calib opencv_imgcodecs)
if(STRIA_BUILD_TESTS)
  set_tests_properties(calib/kamino_calib_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()
