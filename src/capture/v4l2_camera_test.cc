#include "capture/v4l2_camera.h"

#include <fcntl.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <map>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "capture/fake_v4l2_device.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

// A smooth, known scene: a diagonal ramp, so demosaicing and JPEG have little to lose.
cv::Mat Ramp(cv::Size size, int64_t sequence) {
  cv::Mat image(size, CV_8UC1);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      image.at<uint8_t>(y, x) = static_cast<uint8_t>(40 + (x + y) * 150 / (size.width + size.height) + sequence % 8);
    }
  }
  return image;
}

struct Rig {
  explicit Rig(FakeV4l2DeviceOptions device_options = {}) : device(std::move(device_options), &clock) {
    device.SetFrameSource([](int64_t, int64_t sequence, cv::Size size) { return Ramp(size, sequence); });
  }
  V4l2CameraOptions Options() const {
    V4l2CameraOptions options;
    options.device = "/dev/v4l/by-id/usb-Fake_Camera_0001-video-index0";
    options.width = 640;
    options.height = 480;
    options.settle_frames = 0;
    return options;
  }
  VirtualClock clock;
  FakeV4l2Device device;
};

FakeV4l2DeviceOptions OneFormat(const std::string& fourcc, int padding = 0) {
  FakeV4l2DeviceOptions options;
  options.formats = {{StringToFourcc(fourcc), {{64, 48}, {320, 240}}, {30}}};
  options.row_padding_bytes = padding;
  return options;
}

TEST(V4l2CameraTest, UsesTheFormatAndRateTheDriverReturns) {
  Rig rig;
  V4l2CameraOptions options = rig.Options();
  options.width = 1000;  // not offered: the driver picks the nearest size, 1280x720
  options.height = 700;
  options.fps = 25;  // not offered: 30
  V4l2Camera camera(options, &rig.device, &rig.clock);
  EXPECT_EQ(camera.format().fourcc, "GREY");
  EXPECT_EQ(camera.format().width, 1280);
  EXPECT_EQ(camera.format().height, 720);
  EXPECT_DOUBLE_EQ(camera.format().fps, 30);
  const CapturedFrame frame = camera.Next();
  EXPECT_EQ(frame.image.cols, 1280);
  EXPECT_EQ(frame.image.rows, 720);
  EXPECT_EQ(camera.Info().width, 1280);
  EXPECT_THAT(camera.Info().id, HasSubstr("Fake Camera"));
}

TEST(V4l2CameraTest, TakesTheFirstPreferredFormatTheDeviceOffers) {
  FakeV4l2DeviceOptions device_options;
  device_options.formats = {{StringToFourcc("MJPG"), {{64, 48}}, {30}}, {StringToFourcc("YUYV"), {{64, 48}}, {30}}};
  Rig rig(device_options);
  V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
  EXPECT_EQ(camera.format().fourcc, "YUYV");  // YUYV comes before MJPG in the default preference
}

// Every pixel format gives back the scene the fake device exposed: exactly for GREY, YUYV and Y16 (also with
// padded rows), within 1 grey level for demosaiced Bayer, and within 3 levels for MJPG at quality 98.
TEST(V4l2CameraTest, ConvertsEveryPixelFormatToGrey) {
  struct Case {
    std::string fourcc;
    int padding;
    double tolerance;  // max |difference| in 8-bit levels
    int depth;
  };
  for (const Case& c : {Case{"GREY", 0, 0, CV_8U}, Case{"GREY", 32, 0, CV_8U}, Case{"YUYV", 16, 0, CV_8U},
                        Case{"Y16", 0, 0, CV_16U}, Case{"RGGB", 0, 1, CV_8U}, Case{"BA81", 8, 1, CV_8U},
                        Case{"MJPG", 0, 3, CV_8U}}) {
    SCOPED_TRACE(c.fourcc + " padding " + std::to_string(c.padding));
    Rig rig(OneFormat(c.fourcc, c.padding));
    V4l2CameraOptions options = rig.Options();
    options.width = 64;
    options.height = 48;
    V4l2Camera camera(options, &rig.device, &rig.clock);
    ASSERT_EQ(camera.format().fourcc, c.fourcc);
    const CapturedFrame frame = camera.Next();
    ASSERT_EQ(frame.image.depth(), c.depth);
    cv::Mat expected = Ramp({64, 48}, frame.sequence);
    if (c.depth == CV_16U) expected.convertTo(expected, CV_16U, 257);
    cv::Mat got;
    frame.image.convertTo(got, CV_64F, c.depth == CV_16U ? 1.0 / 257 : 1.0);
    cv::Mat want;
    expected.convertTo(want, CV_64F, c.depth == CV_16U ? 1.0 / 257 : 1.0);
    // Bayer interpolation is undefined on the outermost row and column: compare the interior.
    const cv::Rect interior(1, 1, 62, 46);
    EXPECT_LE(cv::norm(got(interior), want(interior), cv::NORM_INF), c.tolerance);
    EXPECT_EQ(camera.Info().bit_depth, c.depth == CV_16U ? 16 : 8);
  }
}

// A smooth colour scene: three ramps in different directions, so each channel differs from the others.
cv::Mat ColourRamp(cv::Size size) {
  cv::Mat image(size, CV_8UC3);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(40 + 3 * x), static_cast<uint8_t>(200 - 2 * y),
                                            static_cast<uint8_t>(60 + x + y));
    }
  }
  return image;
}

// With `colour`, YUYV, Bayer and MJPG give the scene's BGR colours; grey formats are skipped, and a mono camera
// is refused naming the device and what to do.
TEST(V4l2CameraTest, ColourFramesFromYuyvBayerAndMjpg) {
  struct Case {
    std::string fourcc;
    int padding;
    double tolerance;  // max |difference| in 8-bit levels in the interior
  };
  for (const Case& c : {Case{"YUYV", 0, 3}, Case{"YUYV", 16, 3}, Case{"RGGB", 0, 4}, Case{"BA81", 8, 4},
                        Case{"GRBG", 0, 4}, Case{"GBRG", 0, 4}, Case{"MJPG", 0, 6}}) {
    SCOPED_TRACE(c.fourcc + " padding " + std::to_string(c.padding));
    FakeV4l2DeviceOptions device_options = OneFormat(c.fourcc, c.padding);
    // A grey format first: the colour camera must skip it.
    device_options.formats.insert(device_options.formats.begin(), {StringToFourcc("GREY"), {{64, 48}}, {30}});
    Rig rig(device_options);
    rig.device.SetFrameSource([](int64_t, int64_t, cv::Size size) { return ColourRamp(size); });
    V4l2CameraOptions options = rig.Options();
    options.width = 64;
    options.height = 48;
    options.colour = true;
    V4l2Camera camera(options, &rig.device, &rig.clock);
    ASSERT_EQ(camera.format().fourcc, c.fourcc);
    EXPECT_EQ(camera.Info().channels, 3);
    const CapturedFrame frame = camera.Next();
    ASSERT_EQ(frame.image.type(), CV_8UC3);
    const cv::Rect interior(2, 2, 60, 44);
    const cv::Mat expected = ColourRamp({64, 48});
    EXPECT_LE(cv::norm(frame.image(interior), expected(interior), cv::NORM_INF), c.tolerance);
  }
  // A mono camera (grey formats only) asked for colour.
  Rig mono(OneFormat("GREY"));
  V4l2CameraOptions options = mono.Options();
  options.colour = true;
  EXPECT_THAT(InputErrorText([&] { V4l2Camera camera(options, &mono.device, &mono.clock); }),
              HasSubstr("/dev/v4l/by-id/usb-Fake_Camera_0001-video-index0: colour frames were asked for "
                        "(colour-stripe patterns) but it is a mono camera (it offers: GREY). Record colour stripes "
                        "with a colour camera"));
  // A colour camera whose station file lists only grey formats.
  Rig colour_device(OneFormat("YUYV"));
  options.pixel_formats = {"GREY", "Y16"};
  EXPECT_THAT(InputErrorText([&] { V4l2Camera camera(options, &colour_device.device, &colour_device.clock); }),
              HasSubstr("camera.pixel_formats names none of its colour formats (it offers: YUYV). Add YUYV"));
  EXPECT_TRUE(IsColourV4l2Format("YUYV"));
  EXPECT_FALSE(IsColourV4l2Format("Y16"));
}

TEST(V4l2CameraTest, CorruptMjpegIsRejectedByTheConverter) {
  const std::vector<uint8_t> garbage(500, 0x5a);
  const V4l2Format format{"MJPG", 64, 48, 0, 6144, 30};
  EXPECT_TRUE(ConvertV4l2Buffer(garbage.data(), garbage.size(), format).empty());
  const V4l2Format grey{"GREY", 64, 48, 64, 3072, 30};
  EXPECT_TRUE(ConvertV4l2Buffer(garbage.data(), garbage.size(), grey).empty());  // too short for 64x48
}

TEST(V4l2CameraTest, BadDevicesGiveMessagesNamingTheDevice) {
  Rig rig;
  V4l2CameraOptions options = rig.Options();
  options.device = "/dev/video7";
  EXPECT_THAT(InputErrorText([&] { V4l2Camera camera(options, &rig.device, &rig.clock); }),
              HasSubstr("/dev/video7: cannot open the camera: ENOENT"));

  FakeV4l2DeviceOptions meta;
  meta.metadata_node = true;
  Rig metadata_rig(meta);
  EXPECT_THAT(InputErrorText([&] { V4l2Camera camera(metadata_rig.Options(), &metadata_rig.device, &metadata_rig.clock); }),
              HasSubstr("is a metadata node, not a video capture node"));

  Rig uyvy_rig(OneFormat("UYVY"));
  EXPECT_THAT(InputErrorText([&] { V4l2Camera camera(uyvy_rig.Options(), &uyvy_rig.device, &uyvy_rig.clock); }),
              HasSubstr("offers none of the requested pixel formats (it offers: UYVY)"));
  EXPECT_EQ(uyvy_rig.device.num_open_fds(), 0);

  V4l2CameraOptions bad = rig.Options();
  bad.num_buffers = 1;
  EXPECT_THAT(InputErrorText([&] { V4l2Camera camera(bad, &rig.device, &rig.clock); }),
              HasSubstr("num_buffers = 1; must be >= 2"));
}

TEST(V4l2CameraTest, SetsControlsAutoFirstWithReadBack) {
  Rig rig;
  V4l2CameraOptions options = rig.Options();
  options.exposure_us = 10000;   // 100 units of 100 us
  options.gain = 300;            // above the range 0..255: clamped
  options.white_balance_k = 4500;
  options.focus = 37;            // step 5: rounded to 35
  options.power_line_frequency = 1;
  V4l2Camera camera(options, &rig.device, &rig.clock);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_AUTO_PRIORITY), 0);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE), 100);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_GAIN), 255);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_WHITE_BALANCE_TEMPERATURE), 4500);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_FOCUS_ABSOLUTE), 35);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_BACKLIGHT_COMPENSATION), 0);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_POWER_LINE_FREQUENCY), 1);
  EXPECT_DOUBLE_EQ(camera.Info().exposure_us, 10000);
  EXPECT_DOUBLE_EQ(camera.Info().gain, 255);

  const std::vector<std::string>& log = rig.device.control_log();
  auto position = [&](uint32_t id, int value) {
    const auto it =
        std::find(log.begin(), log.end(), "S_EXT_CTRLS " + std::to_string(id) + " " + std::to_string(value));
    EXPECT_NE(it, log.end()) << id;
    return it - log.begin();
  };
  EXPECT_LT(position(V4L2_CID_EXPOSURE_AUTO, 1), position(V4L2_CID_EXPOSURE_ABSOLUTE, 100));
  EXPECT_LT(position(V4L2_CID_AUTOGAIN, 0), position(V4L2_CID_GAIN, 300));
  EXPECT_LT(position(V4L2_CID_AUTO_WHITE_BALANCE, 0), position(V4L2_CID_WHITE_BALANCE_TEMPERATURE, 4500));
  EXPECT_LT(position(V4L2_CID_FOCUS_AUTO, 0), position(V4L2_CID_FOCUS_ABSOLUTE, 37));

  for (const V4l2ControlResult& result : camera.controls()) {
    SCOPED_TRACE(result.name);
    EXPECT_NE(result.status, V4l2ControlResult::Status::kFailed) << result.error;
    EXPECT_NE(result.status, V4l2ControlResult::Status::kMissing);
    const bool adjusted = result.id == V4L2_CID_GAIN || result.id == V4L2_CID_FOCUS_ABSOLUTE;
    EXPECT_EQ(result.status == V4l2ControlResult::Status::kAdjusted, adjusted);
  }
}

// The writes go as VIDIOC_S_EXT_CTRLS, one call per control class and stage: the camera-class auto switches
// (auto exposure, dynamic framerate, continuous focus), the user-class ones (auto gain, auto white balance,
// backlight, power line), then the camera-class values (exposure, focus) and the user-class values (gain, white
// balance temperature). The fake logs every control of a call that passed validation in call order.
TEST(V4l2CameraTest, WritesControlsPerClassThroughExtendedControls) {
  Rig rig;
  V4l2CameraOptions options = rig.Options();
  options.exposure_us = 10000;
  options.gain = 12;
  options.white_balance_k = 4500;
  options.focus = 40;
  options.power_line_frequency = 1;
  V4l2Camera camera(options, &rig.device, &rig.clock);
  auto entry = [](uint32_t id, int value) { return "S_EXT_CTRLS " + std::to_string(id) + " " + std::to_string(value); };
  const std::vector<std::string> expected = {
      entry(V4L2_CID_EXPOSURE_AUTO, 1), entry(V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0), entry(V4L2_CID_FOCUS_AUTO, 0),
      entry(V4L2_CID_AUTOGAIN, 0), entry(V4L2_CID_AUTO_WHITE_BALANCE, 0), entry(V4L2_CID_BACKLIGHT_COMPENSATION, 0),
      entry(V4L2_CID_POWER_LINE_FREQUENCY, 1), entry(V4L2_CID_EXPOSURE_ABSOLUTE, 100),
      entry(V4L2_CID_FOCUS_ABSOLUTE, 40), entry(V4L2_CID_GAIN, 12), entry(V4L2_CID_WHITE_BALANCE_TEMPERATURE, 4500)};
  EXPECT_EQ(rig.device.control_log(), expected);
  for (const V4l2ControlResult& result : camera.controls()) {
    EXPECT_EQ(result.status, V4l2ControlResult::Status::kSet) << result.name;
    EXPECT_EQ(result.actual, result.requested) << result.name;
    EXPECT_EQ(rig.device.ControlValue(result.id), result.requested) << result.name;
  }
}

// A driver without extended controls (ENOTTY, as the kernel answers an ioctl a driver lacks): the same order and
// read-back through S_CTRL/G_CTRL.
TEST(V4l2CameraTest, FallsBackToSCtrlWithoutExtendedControls) {
  FakeV4l2DeviceOptions device_options;
  device_options.ext_controls = false;
  Rig rig(device_options);
  V4l2CameraOptions options = rig.Options();
  options.exposure_us = 10000;
  options.gain = 300;  // clamped to 255
  options.focus = 37;  // rounded to 35
  V4l2Camera camera(options, &rig.device, &rig.clock);
  for (const std::string& line : rig.device.control_log()) EXPECT_THAT(line, ::testing::StartsWith("S_CTRL ")) << line;
  EXPECT_EQ(rig.device.control_log().size(), camera.controls().size());
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE), 100);
  for (const V4l2ControlResult& result : camera.controls()) {
    SCOPED_TRACE(result.name);
    EXPECT_EQ(result.actual, rig.device.ControlValue(result.id));
    const bool adjusted = result.id == V4L2_CID_GAIN || result.id == V4L2_CID_FOCUS_ABSOLUTE;
    EXPECT_EQ(result.status, adjusted ? V4l2ControlResult::Status::kAdjusted : V4l2ControlResult::Status::kSet);
  }
  EXPECT_DOUBLE_EQ(camera.Info().gain, 255);
}

// error_idx < count: a control whose write fails in the middle of a call. The ones before it are written, it is
// reported with its errno, and the ones after it are written by a second call.
TEST(V4l2CameraTest, AFailedWriteInACallIsReportedAndTheRestWritten) {
  FakeV4l2DeviceOptions device_options;
  device_options.control_write_errors = {{V4L2_CID_EXPOSURE_AUTO_PRIORITY, -EIO}, {V4L2_CID_GAIN, -EIO}};
  Rig rig(device_options);
  V4l2CameraOptions options = rig.Options();
  options.exposure_us = 20000;
  options.gain = 50;
  options.white_balance_k = 5000;
  options.focus = 100;
  V4l2Camera camera(options, &rig.device, &rig.clock);
  for (const V4l2ControlResult& result : camera.controls()) {
    SCOPED_TRACE(result.name);
    const bool broken = result.id == V4L2_CID_EXPOSURE_AUTO_PRIORITY || result.id == V4L2_CID_GAIN;
    EXPECT_EQ(result.status, broken ? V4l2ControlResult::Status::kFailed : V4l2ControlResult::Status::kSet);
    if (broken) {
      EXPECT_THAT(result.error, HasSubstr("EIO"));
      EXPECT_EQ(result.actual, rig.device.ControlValue(result.id));  // read back: the default, unchanged
    }
  }
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);  // before the failing one
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_FOCUS_AUTO), 0);                        // after it, second call
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_ABSOLUTE), 200);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_FOCUS_ABSOLUTE), 100);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_WHITE_BALANCE_TEMPERATURE), 5000);  // after the failed gain
  EXPECT_DOUBLE_EQ(camera.Info().gain, -1);  // not set: unknown
}

// error_idx == count: a value refused while the call is checked, nothing written. A camera whose auto exposure
// offers only aperture priority (3) refuses manual (EINVAL); each control is then written on its own, so the
// others of the call are still set, and the exposure time, inactive while auto is on, is refused (EACCES).
TEST(V4l2CameraTest, ARefusedValueFailsAloneAndTheOthersAreSet) {
  FakeV4l2DeviceOptions device_options;
  device_options.controls = DefaultUvcControls();
  for (FakeV4l2Control& control : device_options.controls) {
    if (control.id == V4L2_CID_EXPOSURE_AUTO) control.menu_values = {V4L2_EXPOSURE_APERTURE_PRIORITY};
  }
  Rig rig(device_options);
  V4l2CameraOptions options = rig.Options();
  options.exposure_us = 10000;
  options.focus = 50;
  V4l2Camera camera(options, &rig.device, &rig.clock);
  std::map<uint32_t, V4l2ControlResult> results;
  for (const V4l2ControlResult& result : camera.controls()) results[result.id] = result;
  EXPECT_EQ(results[V4L2_CID_EXPOSURE_AUTO].status, V4l2ControlResult::Status::kFailed);
  EXPECT_THAT(results[V4L2_CID_EXPOSURE_AUTO].error, HasSubstr("EINVAL"));
  EXPECT_EQ(results[V4L2_CID_EXPOSURE_AUTO].actual, V4L2_EXPOSURE_APERTURE_PRIORITY);
  EXPECT_EQ(results[V4L2_CID_EXPOSURE_ABSOLUTE].status, V4l2ControlResult::Status::kFailed);
  EXPECT_THAT(results[V4L2_CID_EXPOSURE_ABSOLUTE].error, HasSubstr("EACCES"));
  EXPECT_EQ(results[V4L2_CID_EXPOSURE_AUTO_PRIORITY].status, V4l2ControlResult::Status::kSet);
  EXPECT_EQ(results[V4L2_CID_FOCUS_AUTO].status, V4l2ControlResult::Status::kSet);
  EXPECT_EQ(results[V4L2_CID_FOCUS_ABSOLUTE].status, V4l2ControlResult::Status::kSet);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_FOCUS_ABSOLUTE), 50);
  EXPECT_DOUBLE_EQ(camera.Info().exposure_us, -1);
  EXPECT_FALSE(camera.Next().image.empty());
}

// The fake's extended controls follow the kernel's rules (VIDIOC_G_EXT_CTRLS documentation, checked against the
// kernel in the vivid guest): one class per call, else EINVAL with error_idx = count for S and G and the control
// for TRY; an unknown id or refused value: error_idx = count for S (nothing changed), the control for G and TRY.
TEST(V4l2CameraTest, FakeExtendedControlsFollowTheKernelsErrorIndexRules) {
  Rig rig;
  const int fd = rig.device.Open("/dev/video0", O_RDWR);
  v4l2_ext_control mixed[2] = {};
  mixed[0].id = V4L2_CID_EXPOSURE_AUTO;
  mixed[0].value = V4L2_EXPOSURE_MANUAL;
  mixed[1].id = V4L2_CID_GAIN;  // user class in a camera-class call
  mixed[1].value = 7;
  v4l2_ext_controls request{};
  request.which = V4L2_CTRL_CLASS_CAMERA;
  request.count = 2;
  request.controls = mixed;
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_S_EXT_CTRLS, &request), -EINVAL);
  EXPECT_EQ(request.error_idx, 2u);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_APERTURE_PRIORITY);  // unchanged
  request.error_idx = 0;
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_TRY_EXT_CTRLS, &request), -EINVAL);
  EXPECT_EQ(request.error_idx, 1u);
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_G_EXT_CTRLS, &request), -EINVAL);
  EXPECT_EQ(request.error_idx, 2u);
  // An unknown id: G and TRY name it, S gives count.
  v4l2_ext_control unknown[2] = {};
  unknown[0].id = V4L2_CID_FOCUS_AUTO;
  unknown[1].id = V4L2_CID_IRIS_ABSOLUTE;  // the fake UVC camera has no iris
  v4l2_ext_controls camera_class{};
  camera_class.which = V4L2_CTRL_CLASS_CAMERA;
  camera_class.count = 2;
  camera_class.controls = unknown;
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_G_EXT_CTRLS, &camera_class), -EINVAL);
  EXPECT_EQ(camera_class.error_idx, 1u);
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_S_EXT_CTRLS, &camera_class), -EINVAL);
  EXPECT_EQ(camera_class.error_idx, 2u);
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_FOCUS_AUTO), 1);  // unchanged
  request.which = V4L2_CTRL_WHICH_CUR_VAL;  // any class
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_G_EXT_CTRLS, &request), 0);
  EXPECT_EQ(mixed[0].value, V4L2_EXPOSURE_APERTURE_PRIORITY);
  v4l2_ext_control focus{};
  focus.id = V4L2_CID_FOCUS_ABSOLUTE;
  focus.value = 37;
  v4l2_ext_controls one{};
  one.which = V4L2_CTRL_CLASS_CAMERA;
  one.count = 1;
  one.controls = &focus;
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_S_EXT_CTRLS, &one), -EACCES);  // continuous autofocus is on
  EXPECT_EQ(one.error_idx, 1u);
  rig.device.Close(fd);
}

// The fake device enforces the rule the order exists for: a manual control is inactive while auto is on.
TEST(V4l2CameraTest, FakeRefusesAManualWriteWhileAutoIsOn) {
  Rig rig;
  const int fd = rig.device.Open("/dev/video0", O_RDWR);
  v4l2_control control{V4L2_CID_EXPOSURE_ABSOLUTE, 100};
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_S_CTRL, &control), -EACCES);
  v4l2_control zero{V4L2_CID_EXPOSURE_AUTO, 0};
  EXPECT_EQ(rig.device.Ioctl(fd, VIDIOC_S_CTRL, &zero), -EINVAL);  // UVC accepts only manual (1) and aperture (3)
  rig.device.Close(fd);
}

TEST(V4l2CameraTest, MissingControlsAreReportedNotFatal) {
  FakeV4l2DeviceOptions device_options;  // vivid-like: gain and autogain only
  device_options.controls = {{V4L2_CID_AUTOGAIN, "Gain, Automatic", V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 1, 0, 0, {}},
                             {V4L2_CID_GAIN, "Gain", V4L2_CTRL_TYPE_INTEGER, 0, 255, 1, 0, V4L2_CID_AUTOGAIN, 0, {}}};
  Rig rig(device_options);
  V4l2CameraOptions options = rig.Options();
  options.exposure_us = 5000;
  options.gain = 10;
  options.white_balance_k = 5000;
  V4l2Camera camera(options, &rig.device, &rig.clock);
  int missing = 0;
  for (const V4l2ControlResult& result : camera.controls()) {
    if (result.status == V4l2ControlResult::Status::kMissing) ++missing;
    if (result.id == V4L2_CID_GAIN) {
      EXPECT_EQ(result.status, V4l2ControlResult::Status::kSet);
    }
  }
  EXPECT_EQ(missing, 3 + 2 + 1);  // exposure (3 controls), white balance (2), backlight compensation
  EXPECT_EQ(rig.device.ControlValue(V4L2_CID_GAIN), 10);
  EXPECT_DOUBLE_EQ(camera.Info().exposure_us, -1);
  EXPECT_FALSE(camera.Next().image.empty());
}

TEST(V4l2CameraTest, TimestampsCarryTheirSource) {
  for (const bool soe : {true, false}) {
    SCOPED_TRACE(soe ? "start of exposure" : "end of frame");
    FakeV4l2DeviceOptions device_options;
    device_options.timestamp_soe = soe;
    Rig rig(device_options);
    V4l2CameraOptions options = rig.Options();
    options.exposure_us = 10000;
    V4l2Camera camera(options, &rig.device, &rig.clock);
    const int64_t period = rig.device.frame_period_ns();
    const CapturedFrame a = camera.Next();
    const CapturedFrame b = camera.Next();
    EXPECT_EQ(b.sequence, a.sequence + 1);
    EXPECT_NEAR(b.timestamp_ns - a.timestamp_ns, period, 1000);  // a timeval carries microseconds
    EXPECT_EQ(a.timestamp_source, soe ? TimestampSource::kStartOfExposure : TimestampSource::kEndOfFrame);
    // The fake's true exposure start of frame n is stream start + n * period; EOF stamps are one period later.
    const int64_t true_start = a.timestamp_ns - (soe ? 0 : period);
    if (soe) {
      EXPECT_EQ(a.exposure_start_ns, true_start);
    } else {
      EXPECT_EQ(a.exposure_start_ns, a.timestamp_ns - 10'000'000 - period);
      EXPECT_LE(a.exposure_start_ns, true_start);  // the estimate errs early
    }
  }
}

TEST(V4l2CameraTest, DrainDiscardsStaleFrames) {
  Rig rig;
  V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
  rig.clock.Advance(300'000'000);  // 300 ms: every buffer fills with a stale frame
  const int64_t shown = rig.clock.NowNs();
  camera.Drain();
  EXPECT_EQ(camera.stats().drained_frames, 4);
  const CapturedFrame fresh = camera.Next();
  EXPECT_GE(fresh.exposure_start_ns, shown - rig.device.frame_period_ns());
  EXPECT_GT(camera.stats().dropped_frames, 0);  // frames with no free buffer were lost: a sequence gap
}

TEST(V4l2CameraTest, RetriesEintrAndWaitsOnEagain) {
  Rig rig;
  rig.device.AddFault({FakeFaultKind::kDqbufEintr, 2, 1});
  rig.device.AddFault({FakeFaultKind::kPollEintr, 3, 1});
  rig.device.AddFault({FakeFaultKind::kDqbufEagain, 4, 1});
  V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
  for (int64_t i = 0; i < 6; ++i) EXPECT_EQ(camera.Next().sequence, i);
  EXPECT_EQ(camera.stats().eintr_retries, 2);
  EXPECT_EQ(camera.stats().corrupt_frames, 0);
  EXPECT_EQ(camera.stats().dropped_frames, 0);
}

TEST(V4l2CameraTest, SkipsCorruptBuffersAndCountsGaps) {
  Rig rig;
  rig.device.AddFault({FakeFaultKind::kErrorFlag, 2, 1});
  rig.device.AddFault({FakeFaultKind::kDrop, 5, 3});
  V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
  std::vector<int64_t> sequences;
  for (int i = 0; i < 6; ++i) sequences.push_back(camera.Next().sequence);
  EXPECT_EQ(sequences, (std::vector<int64_t>{0, 1, 3, 4, 8, 9}));
  EXPECT_EQ(camera.stats().corrupt_frames, 1);
  EXPECT_EQ(camera.stats().dropped_frames, 3);
}

TEST(V4l2CameraTest, RestartsTheStreamOnEio) {
  Rig rig;
  rig.device.AddFault({FakeFaultKind::kEio, 3, 1});
  V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(camera.Next().sequence, i);
  const CapturedFrame after = camera.Next();
  EXPECT_EQ(after.sequence, 0);  // a new stream counts from 0
  EXPECT_FALSE(after.image.empty());
  EXPECT_EQ(camera.stats().stream_restarts, 1);
  EXPECT_EQ(rig.device.num_streamons(), 2);
  EXPECT_EQ(rig.device.num_mapped(), 4);
}

TEST(V4l2CameraTest, GivesUpAfterTooManyEio) {
  Rig rig;
  V4l2CameraOptions options = rig.Options();
  options.max_stream_restarts = 1;
  rig.device.AddFault({FakeFaultKind::kEio, 1, 1});
  V4l2Camera camera(options, &rig.device, &rig.clock);
  camera.Next();
  camera.Next();  // EIO at 1: restart; frame 0 of the new stream
  rig.device.AddFault({FakeFaultKind::kEio, 1, 1});
  EXPECT_THAT(InputErrorText([&] { camera.Next(); }),
              HasSubstr("/dev/v4l/by-id/usb-Fake_Camera_0001-video-index0: streaming failed (VIDIOC_DQBUF: EIO"));
}

TEST(V4l2CameraTest, UnplugEndsWithDeviceGoneAndReleasesEverything) {
  Rig rig;
  rig.device.AddFault({FakeFaultKind::kEnodev, 4, 1});
  {
    V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
    for (int i = 0; i < 4; ++i) camera.Next();
    try {
      camera.Next();
      ADD_FAILURE() << "no DeviceGoneError";
    } catch (const DeviceGoneError& e) {
      EXPECT_THAT(e.what(), HasSubstr("usb-Fake_Camera_0001-video-index0: camera disconnected (ENODEV)"));
      EXPECT_THAT(e.what(), HasSubstr("frames already captured are kept"));
    }
  }
  EXPECT_EQ(rig.device.num_open_fds(), 0);
  EXPECT_EQ(rig.device.num_mapped(), 0);
  rig.device.Replug();
  V4l2Camera again(rig.Options(), &rig.device, &rig.clock);
  EXPECT_FALSE(again.Next().image.empty());
}

// A replugged camera: its by-id path is gone while the old descriptors are open and for the replug time after
// they close, then it opens again and streams; WaitForV4l2Device sees exactly that, on the virtual clock.
TEST(V4l2CameraTest, WaitsForAnUnpluggedCameraToComeBackByItsPath) {
  FakeV4l2DeviceOptions device_options;
  device_options.replug_after_ms = 1500;
  Rig rig(device_options);
  rig.device.AddFault({FakeFaultKind::kEnodev, 2, 1});
  const std::string path = rig.Options().device;
  {
    V4l2Camera camera(rig.Options(), &rig.device, &rig.clock);
    camera.Next();
    camera.Next();
    EXPECT_THROW(camera.Next(), DeviceGoneError);
    // Still open: the kernel keeps the node away until every descriptor is closed.
    EXPECT_FALSE(WaitForV4l2Device(rig.device, rig.clock, path, 3000));
  }
  EXPECT_TRUE(rig.device.ListFolder("/dev/v4l/by-id").empty());
  const int64_t closed = rig.clock.NowNs();
  EXPECT_FALSE(WaitForV4l2Device(rig.device, rig.clock, path, 1000));  // not back yet
  EXPECT_TRUE(WaitForV4l2Device(rig.device, rig.clock, path, 2000, 100));
  EXPECT_GE(rig.clock.NowNs() - closed, 1500'000'000);
  EXPECT_LE(rig.clock.NowNs() - closed, 1600'000'000);  // found within one poll of its return
  EXPECT_EQ(rig.device.ListFolder("/dev/v4l/by-id"), std::vector<std::string>{"usb-Fake_Camera_0001-video-index0"});
  V4l2Camera again(rig.Options(), &rig.device, &rig.clock);
  for (int i = 0; i < 4; ++i) EXPECT_FALSE(again.Next().image.empty());  // the unplug fault fired once
  EXPECT_EQ(rig.device.num_open_fds(), 2);  // the camera and its cancel eventfd; the waits closed theirs
}

TEST(V4l2CameraTest, TimesOutAndCancels) {
  Rig rig;
  V4l2CameraOptions options = rig.Options();
  options.frame_timeout_ms = 500;
  V4l2Camera camera(options, &rig.device, &rig.clock);
  rig.device.AddFault({FakeFaultKind::kDrop, 0, 1000});
  const int64_t before = rig.clock.NowNs();
  EXPECT_THAT(InputErrorText([&] { camera.Next(); }), HasSubstr("no frame within 500 ms"));
  EXPECT_GE(rig.clock.NowNs() - before, 500'000'000);
  camera.Cancel();
  EXPECT_THAT(InputErrorText([&] { camera.Next(); }), HasSubstr("capture cancelled"));
}

TEST(V4l2CameraTest, ListsDevicesWithFormatsAndControls) {
  Rig rig;
  const std::vector<V4l2DeviceDescription> devices = ListV4l2Devices(rig.device);
  ASSERT_EQ(devices.size(), 1u);
  const V4l2DeviceDescription& d = devices[0];
  EXPECT_EQ(d.path, "/dev/video0");
  EXPECT_EQ(d.by_id, "/dev/v4l/by-id/usb-Fake_Camera_0001-video-index0");
  EXPECT_EQ(d.card, "Fake Camera");
  EXPECT_TRUE(d.is_capture);
  ASSERT_EQ(d.formats.size(), 5u);
  EXPECT_EQ(d.formats[0].fourcc, "GREY");
  EXPECT_EQ(d.formats[0].sizes, (std::vector<std::string>{"640x480@30,15", "1280x720@30,15"}));
  ASSERT_EQ(d.controls.size(), DefaultUvcControls().size());
  for (size_t i = 1; i < d.controls.size(); ++i) EXPECT_LT(d.controls[i - 1].id, d.controls[i].id);
  bool saw_gain = false;
  for (const auto& control : d.controls) {
    if (control.id != V4L2_CID_GAIN) continue;
    saw_gain = true;
    EXPECT_EQ(control.maximum, 255);
    EXPECT_TRUE(control.inactive);  // auto gain is on by default
  }
  EXPECT_TRUE(saw_gain);
  EXPECT_EQ(rig.device.num_open_fds(), 0);
}

}  // namespace
}  // namespace stria
