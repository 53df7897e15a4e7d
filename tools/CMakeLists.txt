add_executable(stria stria.cc flags.cc cmd_calibration.cc cmd_import.cc cmd_patterns.cc cmd_reconstruct.cc
  cmd_simulate.cc cmd_calibrate.cc calibrate_wizard.cc cmd_record.cc cmd_devices.cc
  cmd_carve.cc cmd_fuse.cc cmd_calibrate_turntable.cc)
target_link_libraries(stria PRIVATE stria_pipeline stria_calib stria_wizard)
target_include_directories(stria PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
stria_target_defaults(stria)
