stria_add_library(capture
  SRCS camera.cc session.cc
  PUBLIC_LINK_LIBS stria_pattern stria_util opencv_core
  PRIVATE_LINK_LIBS yaml-cpp)

stria_add_test(MODULE capture NAME session_test SRCS session_test.cc LINK_LIBS stria_capture opencv_imgcodecs)

# Projector outputs: the DLPC350 (LightCrafter 4500) protocol, its HID transports and projector (docs/devices.md).
target_sources(stria_capture PRIVATE dlpc350_protocol.cc)
stria_add_test(MODULE capture NAME dlpc350_protocol_test SRCS dlpc350_protocol_test.cc LINK_LIBS stria_capture)
target_sources(stria_capture PRIVATE hid_transport.cc dlpc350_client.cc dlpc350_model.cc dlpc350_projector.cc)
stria_add_test(MODULE capture NAME dlpc350_client_test SRCS dlpc350_client_test.cc LINK_LIBS stria_capture)
stria_add_test(MODULE capture NAME dlpc350_projector_test SRCS dlpc350_projector_test.cc LINK_LIBS stria_capture)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
target_sources(stria_capture PRIVATE libusb_hid_transport.cc)
target_link_libraries(stria_capture PRIVATE PkgConfig::LIBUSB)
stria_add_test(MODULE capture NAME libusb_hid_transport_test SRCS libusb_hid_transport_test.cc LINK_LIBS stria_capture)
pkg_check_modules(PROJECTOR_X11 REQUIRED IMPORTED_TARGET glfw3 gl x11 xrandr)
target_sources(stria_capture PRIVATE display_projector.cc)
target_link_libraries(stria_capture PRIVATE PkgConfig::PROJECTOR_X11)
stria_add_test(MODULE capture NAME display_projector_test SRCS display_projector_test.cc
               LINK_LIBS stria_capture PkgConfig::PROJECTOR_X11 opencv_core)
# The QEMU guests test the kernel's side of V4L2 and USB; the same Stria code runs under the sanitizers against
# the fake device and transport, so sanitizer builds leave them out.
# The QEMU USB gadget test: a guest with dummy_hcd + f_hid posing as 0451:6401, the state model behind it and the
# real libusb transport in front (qemu/run-usb-gadget-test; skipped with the reason when qemu or the kernel is absent).
if(STRIA_BUILD_TESTS AND NOT STRIA_SANITIZE)
  foreach(program dlpc350_gadget_responder dlpc350_gadget_check)
    add_executable(${program} qemu/${program}.cc)
    target_link_libraries(${program} PRIVATE stria_capture)
    target_link_options(${program} PRIVATE -Wl,--as-needed)
    stria_target_defaults(${program})
  endforeach()
  add_test(NAME capture/usb_gadget_qemu
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/qemu/run-usb-gadget-test ${PROJECT_BINARY_DIR}/qemu-usb-gadget
                   $<TARGET_FILE:dlpc350_gadget_responder> $<TARGET_FILE:dlpc350_gadget_check>)
  set_tests_properties(capture/usb_gadget_qemu PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 COST 1000)
endif()

# Camera: V4L2 system calls behind V4l2Io, a fake device for tests, V4l2Camera (docs/devices.md).
target_sources(stria_capture PRIVATE clock.cc v4l2_io.cc fake_v4l2_device.cc v4l2_camera.cc)
target_link_libraries(stria_capture PRIVATE opencv_imgproc opencv_imgcodecs)
stria_add_test(MODULE capture NAME v4l2_camera_test SRCS v4l2_camera_test.cc LINK_LIBS stria_capture)
target_sources(stria_capture PRIVATE sync.cc)
stria_add_test(MODULE capture NAME sync_test SRCS sync_test.cc LINK_LIBS stria_capture)
target_sources(stria_capture PRIVATE station.cc)
# A V4L2 output node as a projector (vivid's output-to-capture loop in the QEMU guest; docs/devices.md).
target_sources(stria_capture PRIVATE v4l2_output_projector.cc)
target_link_libraries(stria_capture PRIVATE Threads::Threads)
stria_add_test(MODULE capture NAME v4l2_output_projector_test SRCS v4l2_output_projector_test.cc
               LINK_LIBS stria_capture)
# The QEMU vivid test: the real V4l2Camera against the kernel's vivid driver in a guest (qemu/run-vivid-test;
# skipped with the reason when qemu or the kernel is absent).
if(STRIA_BUILD_TESTS AND NOT STRIA_SANITIZE)
  add_executable(vivid_check qemu/vivid_check.cc)
  target_link_libraries(vivid_check PRIVATE stria_pipeline stria_decode stria_capture)
  target_link_options(vivid_check PRIVATE -Wl,--as-needed)
  stria_target_defaults(vivid_check)
  add_test(NAME capture/vivid_qemu
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/qemu/run-vivid-test ${PROJECT_BINARY_DIR}/qemu-vivid
                   $<TARGET_FILE:vivid_check>)
  set_tests_properties(capture/vivid_qemu PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 COST 1000)
endif()
