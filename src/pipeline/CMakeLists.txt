stria_add_library(pipeline
  SRCS evaluate.cc import.cc previews.cc reconstruct.cc reconstruct_colour.cc turntable_scan.cc
  PUBLIC_LINK_LIBS stria_triangulate stria_decode stria_sim stria_capture stria_geometry stria_util
  PRIVATE_LINK_LIBS opencv_imgproc)

# The per-scene accuracy suite (nine full-size scans): Release only (three minutes under the sanitizers; the same
# code runs there in e2e/cli_test and e2e/kamino_test).
stria_add_test(MODULE pipeline NAME reconstruct_test SRCS reconstruct_test.cc LINK_LIBS stria_pipeline RELEASE_ONLY SLOW)
stria_add_test(MODULE pipeline NAME reconstruct_colour_test SRCS reconstruct_colour_test.cc LINK_LIBS stria_pipeline)
stria_add_test(MODULE pipeline NAME multiview_test SRCS multiview_test.cc LINK_LIBS stria_pipeline)
# stria carve: the carve of a multi-view session (docs/carving.md).
target_sources(stria_pipeline PRIVATE carve_scan.cc)
target_link_libraries(stria_pipeline PUBLIC stria_carve)
stria_add_test(MODULE pipeline NAME carve_scan_test SRCS carve_scan_test.cc LINK_LIBS stria_pipeline SLOW)
# stria record: a scan at the station, sessions written as they are captured (docs/devices.md).
target_sources(stria_pipeline PRIVATE record.cc)
stria_add_test(MODULE pipeline NAME record_test SRCS record_test.cc LINK_LIBS stria_pipeline)
# stria fuse / stria scan: the fused model of a multi-view session (docs/fusion.md).
target_sources(stria_pipeline PRIVATE fuse_scan.cc)
target_link_libraries(stria_pipeline PUBLIC stria_fuse)
stria_add_test(MODULE pipeline NAME fuse_scan_test SRCS fuse_scan_test.cc LINK_LIBS stria_pipeline SLOW)
