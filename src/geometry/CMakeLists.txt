stria_add_library(geometry
  SRCS calibration.cc fit.cc lens_model.cc mesh.cc rigid3.cc turntable.cc
  PUBLIC_LINK_LIBS stria_util Eigen3::Eigen
  PRIVATE_LINK_LIBS opencv_core opencv_calib3d)

# The lens and calibration tests cross-check against OpenCV (projectPoints, undistortPoints, FileStorage).
stria_add_test(MODULE geometry NAME lens_model_test SRCS lens_model_test.cc
  LINK_LIBS stria_geometry opencv_core opencv_calib3d)
stria_add_test(MODULE geometry NAME rigid3_test SRCS rigid3_test.cc LINK_LIBS stria_geometry)
stria_add_test(MODULE geometry NAME calibration_test SRCS calibration_test.cc
  LINK_LIBS stria_geometry opencv_core opencv_calib3d)
stria_add_test(MODULE geometry NAME fit_test SRCS fit_test.cc LINK_LIBS stria_geometry)
stria_add_test(MODULE geometry NAME mesh_test SRCS mesh_test.cc LINK_LIBS stria_geometry)
stria_add_test(MODULE geometry NAME turntable_test SRCS turntable_test.cc LINK_LIBS stria_geometry)
