find_package(Ceres REQUIRED)

stria_add_library(calib
  SRCS board_detect.cc calibrate.cc calibrate_session.cc charuco_board.cc
  PUBLIC_LINK_LIBS stria_capture stria_decode stria_geometry stria_pattern stria_util opencv_core Eigen3::Eigen
  PRIVATE_LINK_LIBS opencv_imgproc opencv_calib3d opencv_aruco Ceres::ceres)

stria_add_test(MODULE calib NAME board_detect_test SRCS board_detect_test.cc LINK_LIBS stria_calib stria_sim)
stria_add_test(MODULE calib NAME calibrate_test SRCS calibrate_test.cc LINK_LIBS stria_calib stria_sim opencv_imgproc)
stria_add_test(MODULE calib NAME calibrate_session_test SRCS calibrate_session_test.cc LINK_LIBS stria_calib stria_sim
               opencv_imgproc SLOW)
# The accuracy against the truth (20 poses, Monte Carlo, 20 rendered poses): Release only (9 minutes under the
# sanitizers; the same solver, decoder and corner code run there in calibrate_test and calibrate_session_test).
stria_add_test(MODULE calib NAME calibrate_accuracy_test SRCS calibrate_accuracy_test.cc LINK_LIBS stria_calib stria_sim
               RELEASE_ONLY)
stria_add_test(MODULE calib NAME calibrate_session_accuracy_test SRCS calibrate_session_accuracy_test.cc
               LINK_LIBS stria_calib stria_sim stria_triangulate RELEASE_ONLY)
stria_add_test(MODULE calib NAME kamino_calib_test SRCS kamino_calib_test.cc LINK_LIBS stria_calib stria_triangulate
               opencv_imgcodecs opencv_imgproc)
if(STRIA_BUILD_TESTS)
  set_tests_properties(calib/kamino_calib_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()
stria_add_test(MODULE calib NAME charuco_board_test SRCS charuco_board_test.cc LINK_LIBS stria_calib stria_sim opencv_imgproc
               SLOW)
# Turntable-axis calibration from a board on the turntable (docs/carving.md).
target_sources(stria_calib PRIVATE turntable_axis.cc)
target_link_libraries(stria_calib PRIVATE yaml-cpp)
stria_add_test(MODULE calib NAME turntable_axis_test SRCS turntable_axis_test.cc LINK_LIBS stria_calib stria_sim opencv_imgproc)
# The plane check (a plane scanned with recovered calibrations against the true one): Release only (a rendered scan
# and three 20-pose dense solves; the same solver, decoder and triangulation run under the sanitizers elsewhere).
stria_add_test(MODULE calib NAME calibrate_plane_accuracy_test SRCS calibrate_plane_accuracy_test.cc
               LINK_LIBS stria_calib stria_sim stria_triangulate RELEASE_ONLY)
