// The display projector: output selection against fake RandR lists, and the real window under Xvfb (started by
// the test on a free display number; skipped with the reason when Xvfb is not installed). Ground truth: the
// pattern images. The screen is read back with XGetImage; the window's rectangle must equal the pattern pixel for
// pixel and everything outside it must be as it was before the window opened.
#include "capture/display_projector.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <random>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "pattern/gray_code.h"
#include "util/test_util.h"

// After OpenCV: Xlib defines macros (Complex, Status) that clash with its names.
#include <X11/Xlib.h>
#include <X11/Xutil.h>

extern char** environ;

#ifdef STRIA_SANITIZED_BUILD
#include <dlfcn.h>
// Mesa's GLX and its software rasteriser keep a few allocations past glfwTerminate; they are not Stria's leaks.
// Mesa unloads the DRI driver, after which LeakSanitizer cannot name the module of those stacks: keep the
// libraries loaded (RTLD_NODELETE) so that the suppressions below match them.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:libGLX\nleak:libGLX_mesa\nleak:swrast_dri\nleak:libgallium\nleak:libLLVM\nleak:libX11\n"
         "leak:libglfw\nleak:libdrm\nleak:libexpat\nleak:libglapi\n";
}
namespace {
const bool kMesaPinned = [] {
  for (const char* library : {"libGLX_mesa.so.0", "libglapi.so.0", "/usr/lib/x86_64-linux-gnu/dri/swrast_dri.so"}) {
    dlopen(library, RTLD_LAZY | RTLD_LOCAL | RTLD_NODELETE);
  }
  return true;
}();
}  // namespace
#endif

namespace stria {
namespace {

using ::testing::HasSubstr;

std::vector<DisplayOutput> FakeOutputs() {
  return {{"eDP-1", true, true, 0, 0, 1920, 1080},
          {"HDMI-1", true, true, 1920, 0, 1280, 800},
          {"DP-2", false, false, 0, 0, 0, 0}};
}

DisplayProjectorOptions Hdmi() {
  DisplayProjectorOptions options;
  options.output = "HDMI-1";
  options.output_x = 1920;
  options.output_width = 1280;
  options.output_height = 800;
  return options;
}

TEST(DisplayProjector, PicksTheNamedOutputWithItsExactGeometry) {
  const ScreenRect rect = ProjectorRect(FakeOutputs(), Hdmi());
  EXPECT_EQ(rect.x, 1920);
  EXPECT_EQ(rect.y, 0);
  EXPECT_EQ(rect.width, 1280);
  EXPECT_EQ(rect.height, 800);
  DisplayProjectorOptions region = Hdmi();
  region.region_x = 100;
  region.region_y = 50;
  region.region_width = 640;
  region.region_height = 480;
  const ScreenRect part = ProjectorRect(FakeOutputs(), region);
  EXPECT_EQ(part.x, 2020);
  EXPECT_EQ(part.y, 50);
  EXPECT_EQ(part.width, 640);
}

TEST(DisplayProjector, WrongOutputsAreClearErrors) {
  DisplayProjectorOptions missing = Hdmi();
  missing.output = "HDMI-2";
  EXPECT_EQ(InputErrorText([&] { ProjectorRect(FakeOutputs(), missing); }),
            "display output HDMI-2: not found (the X server has: eDP-1 1920x1080+0+0, HDMI-1 1280x800+1920+0, DP-2 "
            "(disconnected)). Connect the projector, or fix `output` in the station file");
  DisplayProjectorOptions moved = Hdmi();
  moved.output_x = 0;
  EXPECT_EQ(InputErrorText([&] { ProjectorRect(FakeOutputs(), moved); }),
            "display output HDMI-1: is 1280x800+1920+0, the station file says 1280x800+0+0. Set the output to "
            "1280x800+0+0 with xrandr, or fix the station file");
  DisplayProjectorOptions off = Hdmi();
  off.output = "DP-2";
  EXPECT_THAT(InputErrorText([&] { ProjectorRect(FakeOutputs(), off); }),
              HasSubstr("display output DP-2: is not active"));
  DisplayProjectorOptions too_big = Hdmi();
  too_big.region_x = 1000;
  too_big.region_width = 640;
  too_big.region_height = 480;
  EXPECT_THAT(InputErrorText([&] { ProjectorRect(FakeOutputs(), too_big); }),
              HasSubstr("DisplayProjectorOptions: region_x + region_width = 1640; must be <= output_width = 1280"));
  EXPECT_EQ(InputErrorText([&] { ListDisplayOutputs(":987654"); }),
            "X display :987654: cannot be opened. Run on the station's X11 session, or set DISPLAY");
}

// Runs Xvfb on a display number it picks itself (-displayfd), for the life of the fixture.
class XvfbTest : public ::testing::Test {
 protected:
  static constexpr int kScreenWidth = 640, kScreenHeight = 240;

  void SetUp() override {
    if (access("/usr/bin/Xvfb", X_OK) != 0) GTEST_SKIP() << "Xvfb is not installed (Debian package xvfb)";
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const std::string fd_text = std::to_string(fds[1]);
    const std::string screen = std::to_string(kScreenWidth) + "x" + std::to_string(kScreenHeight) + "x24";
    const char* argv[] = {"Xvfb",         "-displayfd", fd_text.c_str(), "-screen",  "0",
                          screen.c_str(), "-nolisten",  "tcp",           "-noreset", nullptr};
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    ASSERT_EQ(posix_spawn(&pid_, "/usr/bin/Xvfb", &actions, nullptr, const_cast<char**>(argv), environ), 0);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    std::string number;
    char c = 0;
    while (read(fds[0], &c, 1) == 1 && c != '\n') number += c;
    close(fds[0]);
    ASSERT_FALSE(number.empty()) << "Xvfb did not report its display";
    display_name_ = ":" + number;
    setenv("DISPLAY", display_name_.c_str(), 1);
    display_ = XOpenDisplay(display_name_.c_str());
    ASSERT_NE(display_, nullptr);
  }

  void TearDown() override {
    if (display_ != nullptr) XCloseDisplay(display_);
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }

  // The whole screen as BGR.
  cv::Mat Grab() {
    XImage* image =
        XGetImage(display_, DefaultRootWindow(display_), 0, 0, kScreenWidth, kScreenHeight, AllPlanes, ZPixmap);
    EXPECT_NE(image, nullptr);
    cv::Mat out(kScreenHeight, kScreenWidth, CV_8UC3);
    for (int y = 0; y < kScreenHeight; ++y) {
      for (int x = 0; x < kScreenWidth; ++x) {
        const unsigned long pixel = XGetPixel(image, x, y);
        out.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(pixel & 0xFF), static_cast<uint8_t>(pixel >> 8 & 0xFF),
                                            static_cast<uint8_t>(pixel >> 16 & 0xFF));
      }
    }
    XDestroyImage(image);
    return out;
  }

  pid_t pid_ = -1;
  std::string display_name_;
  Display* display_ = nullptr;
};

TEST_F(XvfbTest, ShowsPatternsPixelForPixelInsideTheRegionOnly) {
  const std::vector<DisplayOutput> outputs = ListDisplayOutputs();
  ASSERT_EQ(outputs.size(), 1u);  // Xvfb has one RandR output, "screen", covering the screen
  EXPECT_EQ(outputs[0].name, "screen");
  EXPECT_EQ(outputs[0].width, kScreenWidth);

  DisplayProjectorOptions options;
  options.output = "screen";
  options.output_width = kScreenWidth;
  options.output_height = kScreenHeight;
  options.region_x = 240;  // the "projector" part of the screen; the rest stands for the operator's desktop
  options.region_y = 16;
  options.region_width = 320;
  options.region_height = 200;
  const cv::Mat before = Grab();
  MonotonicClock clock;
  DisplayProjector projector(options, &clock);
  EXPECT_EQ(projector.Info().width, 320);

  GrayCodeOptions gray;
  gray.projector_width = 320;
  gray.projector_height = 200;
  const PatternSequenceSpec spec = ToSpec(gray);
  std::vector<cv::Mat> patterns = {RenderPattern(spec, 2), RenderPattern(spec, 5)};
  cv::Mat noise(200, 320, CV_8UC1), colour(200, 320, CV_8UC3);
  cv::RNG rng(kTestSeed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  rng.fill(colour, cv::RNG::UNIFORM, 0, 256);
  patterns.push_back(noise);
  patterns.push_back(colour);
  projector.Load(patterns);

  const cv::Rect inside(240, 16, 320, 200);
  for (int k = 0; k < projector.NumLoaded(); ++k) {
    const ShowResult shown = projector.Show(k);
    EXPECT_EQ(shown.pattern, k);
    EXPECT_GT(shown.shown_at_ns, 0);
    const cv::Mat screen = Grab();
    cv::Mat expected;
    if (patterns[static_cast<size_t>(k)].channels() == 1) {
      cv::merge(std::vector<cv::Mat>(3, patterns[static_cast<size_t>(k)]), expected);
    } else {
      expected = patterns[static_cast<size_t>(k)];
    }
    cv::Mat diff;
    cv::absdiff(screen(inside), expected, diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << "pattern " << k << ": pixels differ inside the region";
    cv::Mat outside_now = screen.clone(), outside_before = before.clone();
    outside_now(inside).setTo(0);
    outside_before(inside).setTo(0);
    cv::absdiff(outside_now, outside_before, diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << "pattern " << k << ": the window spills outside";
  }
}

TEST_F(XvfbTest, AGeometryTheServerDoesNotHaveIsRefused) {
  DisplayProjectorOptions options;
  options.output = "screen";
  options.output_width = 1280;
  options.output_height = 800;
  MonotonicClock clock;
  EXPECT_EQ(InputErrorText([&] { DisplayProjector projector(options, &clock); }),
            "display output screen: is 640x240+0+0, the station file says 1280x800+0+0. Set the output to "
            "1280x800+0+0 with xrandr, or fix the station file");
}

}  // namespace
}  // namespace stria
