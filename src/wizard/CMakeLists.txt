# The calibration wizard (docs/calibration.md, "The wizard"): the state machine `stria calibrate` drives, its pose
# sources (simulated rig, recorded session, station) and the projector response and latency measurement. Above
# pipeline because the station pose source records through pipeline/record.h and the simulated one renders with
# sim; calib stays free of both.
stria_add_library(wizard
  SRCS pose_source.cc response.cc turntable_step.cc wizard.cc
  PUBLIC_LINK_LIBS stria_calib stria_pipeline stria_sim stria_capture stria_util opencv_core
  PRIVATE_LINK_LIBS opencv_imgproc opencv_calib3d)

stria_add_test(MODULE wizard NAME wizard_test SRCS wizard_test.cc LINK_LIBS stria_wizard SLOW)
stria_add_test(MODULE wizard NAME response_test SRCS response_test.cc LINK_LIBS stria_wizard)
stria_add_test(MODULE wizard NAME turntable_step_test SRCS turntable_step_test.cc LINK_LIBS stria_wizard)
