stria_add_library(util
  SRCS error.cc file_util.cc image_io.cc json_writer.cc logging.cc parse.cc time_util.cc
  PUBLIC_LINK_LIBS opencv_core
  PRIVATE_LINK_LIBS opencv_imgcodecs)

if(STRIA_BUILD_TESTS)
  add_library(stria_test_main STATIC test_main.cc test_util.cc)
  target_link_libraries(stria_test_main PUBLIC stria_util GTest::gtest)
  target_compile_definitions(stria_test_main PRIVATE STRIA_SOURCE_DIR_DEFAULT="${PROJECT_SOURCE_DIR}")
  stria_target_defaults(stria_test_main)
  stria_add_test(MODULE util NAME util_test SRCS util_test.cc LINK_LIBS stria_util)
endif()
