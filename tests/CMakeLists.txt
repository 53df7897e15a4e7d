# End-to-end tests: the stria binary on simulated sessions, and the real third-party session in
# ../shared/datasets (skipped, with the reason, where it is absent).
stria_add_test(MODULE e2e NAME cli_test SRCS cli_test.cc LINK_LIBS stria_util opencv_core)
add_dependencies(test_e2e_cli_test stria)
# The calibration wizard typed at on a pseudo-terminal (forkpty) like an operator.
stria_add_test(MODULE e2e NAME calibrate_wizard_test SRCS calibrate_wizard_test.cc
  LINK_LIBS stria_calib stria_sim stria_geometry stria_util SLOW)
add_dependencies(test_e2e_calibrate_wizard_test stria)
# ChArUco boards through stria simulate and stria calibrate, partial views included.
stria_add_test(MODULE e2e NAME charuco_cli_test SRCS charuco_cli_test.cc LINK_LIBS stria_sim stria_geometry stria_util)
add_dependencies(test_e2e_charuco_cli_test stria)
# stria calibrate's one flag parser, its --help and --dense through both paths.
stria_add_test(MODULE e2e NAME calibrate_cli_test SRCS calibrate_cli_test.cc LINK_LIBS stria_sim stria_geometry stria_util)
add_dependencies(test_e2e_calibrate_cli_test stria)
stria_add_test(MODULE e2e NAME kamino_test SRCS kamino_test.cc
  LINK_LIBS stria_pipeline opencv_structured_light opencv_imgcodecs opencv_calib3d opencv_imgproc)
# Without ../shared/datasets the test skips itself (GTEST_SKIP, with the reason); let CTest show it as skipped.
set_tests_properties(e2e/kamino_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
