#include "capture/display_projector.h"

#include <cstdlib>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/options.h"

// After OpenCV: Xlib defines macros (Complex, Status) that clash with its names.
#define GLFW_INCLUDE_NONE
#include <GL/gl.h>
#include <GLFW/glfw3.h>
#include <X11/Xlib.h>
#include <X11/extensions/Xrandr.h>

namespace stria {
namespace {

std::string DisplayName(const std::string& display_name) {
  if (!display_name.empty()) return display_name;
  const char* env = std::getenv("DISPLAY");
  return env ? env : "";
}

std::string Geometry(int x, int y, int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height) + "+" + std::to_string(x) + "+" + std::to_string(y);
}

std::string glfw_error;  // the last GLFW error, for messages
void OnGlfwError(int /*code*/, const char* description) { glfw_error = description ? description : "?"; }

}  // namespace

std::vector<DisplayOutput> ListDisplayOutputs(const std::string& display_name) {
  const std::string name = DisplayName(display_name);
  const std::string where = "X display " + (name.empty() ? std::string("(DISPLAY unset)") : name);
  Display* display = XOpenDisplay(name.empty() ? nullptr : name.c_str());
  if (display == nullptr) {
    ThrowInputError(where, "cannot be opened", "Run on the station's X11 session, or set DISPLAY");
  }
  int event_base = 0, error_base = 0;
  if (!XRRQueryExtension(display, &event_base, &error_base)) {
    XCloseDisplay(display);
    ThrowInputError(where, "has no RandR extension", "Stria needs XRandR to find the projector's output");
  }
  std::vector<DisplayOutput> outputs;
  XRRScreenResources* resources = XRRGetScreenResourcesCurrent(display, DefaultRootWindow(display));
  for (int i = 0; resources != nullptr && i < resources->noutput; ++i) {
    XRROutputInfo* info = XRRGetOutputInfo(display, resources, resources->outputs[i]);
    if (info == nullptr) continue;
    DisplayOutput output;
    output.name.assign(info->name, static_cast<size_t>(info->nameLen));
    output.connected = info->connection == RR_Connected;
    if (info->crtc != 0) {
      XRRCrtcInfo* crtc = XRRGetCrtcInfo(display, resources, info->crtc);
      if (crtc != nullptr) {
        output.active = crtc->mode != 0;
        output.x = crtc->x;
        output.y = crtc->y;
        output.width = static_cast<int>(crtc->width);
        output.height = static_cast<int>(crtc->height);
        XRRFreeCrtcInfo(crtc);
      }
    }
    XRRFreeOutputInfo(info);
    outputs.push_back(output);
  }
  if (resources != nullptr) XRRFreeScreenResources(resources);
  XCloseDisplay(display);
  return outputs;
}

std::string DisplayProjectorOptions::Check() const {
  STRIA_CHECK_OPTION(!output.empty(), "output is empty; name the projector's RandR output (see `xrandr`)");
  STRIA_CHECK_OPTION_GT(output_width, 0);
  STRIA_CHECK_OPTION_GT(output_height, 0);
  STRIA_CHECK_OPTION_GE(region_x, 0);
  STRIA_CHECK_OPTION_GE(region_y, 0);
  STRIA_CHECK_OPTION_GE(region_width, 0);
  STRIA_CHECK_OPTION_GE(region_height, 0);
  STRIA_CHECK_OPTION((region_width == 0) == (region_height == 0),
                     "region_width and region_height must both be 0 (whole output) or both be set");
  const int width = region_width ? region_width : output_width;
  const int height = region_height ? region_height : output_height;
  if (region_x + width > output_width) {
    return "region_x + region_width = " + std::to_string(region_x + width) +
           "; must be <= output_width = " + std::to_string(output_width);
  }
  if (region_y + height > output_height) {
    return "region_y + region_height = " + std::to_string(region_y + height) +
           "; must be <= output_height = " + std::to_string(output_height);
  }
  return {};
}

ScreenRect ProjectorRect(const std::vector<DisplayOutput>& outputs, const DisplayProjectorOptions& options) {
  ThrowIfInvalid(options, "DisplayProjectorOptions");
  std::string available;
  const DisplayOutput* match = nullptr;
  for (const DisplayOutput& output : outputs) {
    if (!available.empty()) available += ", ";
    available += output.name + (output.active ? " " + Geometry(output.x, output.y, output.width, output.height)
                                              : std::string(output.connected ? " (off)" : " (disconnected)"));
    if (output.name == options.output) match = &output;
  }
  if (available.empty()) available = "none";
  const std::string where = "display output " + options.output;
  const std::string wanted = Geometry(options.output_x, options.output_y, options.output_width, options.output_height);
  if (match == nullptr) {
    ThrowInputError(where, "not found (the X server has: " + available + ")",
                    "Connect the projector, or fix `output` in the station file");
  }
  if (!match->active) {
    ThrowInputError(where, "is not active (the X server has: " + available + ")",
                    "Enable it, e.g. xrandr --output " + options.output + " --mode " +
                        std::to_string(options.output_width) + "x" + std::to_string(options.output_height) + " --pos " +
                        std::to_string(options.output_x) + "x" + std::to_string(options.output_y));
  }
  const std::string actual = Geometry(match->x, match->y, match->width, match->height);
  if (actual != wanted) {
    ThrowInputError(where, "is " + actual + ", the station file says " + wanted,
                    "Set the output to " + wanted + " with xrandr, or fix the station file");
  }
  ScreenRect rect;
  rect.x = options.output_x + options.region_x;
  rect.y = options.output_y + options.region_y;
  rect.width = options.region_width ? options.region_width : options.output_width;
  rect.height = options.region_height ? options.region_height : options.output_height;
  return rect;
}

struct DisplayProjector::Window {
  GLFWwindow* window = nullptr;
  ~Window() {
    if (window != nullptr) glfwDestroyWindow(window);
    glfwTerminate();
  }
};

DisplayProjector::DisplayProjector(const DisplayProjectorOptions& options, Clock* clock)
    : options_(options), clock_(clock) {
  STRIA_CHECK(clock_ != nullptr);
  rect_ = ProjectorRect(ListDisplayOutputs(), options_);
  const std::string where = "display output " + options_.output;
  glfwSetErrorCallback(OnGlfwError);
  if (!glfwInit()) ThrowInputError(where, "GLFW cannot start: " + glfw_error, "Run in an X11 session");
  window_ = std::make_unique<Window>();
  glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
  glfwWindowHint(GLFW_DECORATED, GLFW_FALSE);
  glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
  glfwWindowHint(GLFW_AUTO_ICONIFY, GLFW_FALSE);
  glfwWindowHint(GLFW_FLOATING, GLFW_TRUE);
  glfwWindowHint(GLFW_FOCUS_ON_SHOW, GLFW_FALSE);
  glfwWindowHint(GLFW_SCALE_TO_MONITOR, GLFW_FALSE);
  window_->window = glfwCreateWindow(rect_.width, rect_.height, "stria projector", nullptr, nullptr);
  if (window_->window == nullptr) {
    ThrowInputError(where, "cannot open an OpenGL window: " + glfw_error, "Check the X server's GLX support");
  }
  glfwSetWindowPos(window_->window, rect_.x, rect_.y);
  glfwShowWindow(window_->window);
  glfwMakeContextCurrent(window_->window);
  glfwSwapInterval(1);
  glfwPollEvents();
  int x = 0, y = 0, fb_width = 0, fb_height = 0;
  glfwGetWindowPos(window_->window, &x, &y);
  glfwGetFramebufferSize(window_->window, &fb_width, &fb_height);
  if (x != rect_.x || y != rect_.y || fb_width != rect_.width || fb_height != rect_.height) {
    ThrowInputError(where,
                    "the window ended up at " + Geometry(x, y, fb_width, fb_height) + " instead of " +
                        Geometry(rect_.x, rect_.y, rect_.width, rect_.height),
                    "Turn off desktop scaling, and use an X11 session without a window manager that moves windows");
  }
  glViewport(0, 0, rect_.width, rect_.height);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glDisable(GL_DITHER);
  glClearColor(0, 0, 0, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  glfwSwapBuffers(window_->window);
  glFinish();
}

DisplayProjector::~DisplayProjector() = default;

ProjectorInfo DisplayProjector::Info() const {
  return ProjectorInfo{"display " + options_.output, rect_.width, rect_.height};
}

void DisplayProjector::Load(const std::vector<cv::Mat>& patterns) {
  std::vector<cv::Mat> flipped;
  for (size_t k = 0; k < patterns.size(); ++k) {
    const cv::Mat& p = patterns[k];
    STRIA_CHECK(p.cols == rect_.width && p.rows == rect_.height)
        << "pattern " << k << " is " << p.cols << "x" << p.rows << ", the window " << rect_.width << "x"
        << rect_.height;
    STRIA_CHECK(p.type() == CV_8UC1 || p.type() == CV_8UC3) << "pattern " << k << " type " << p.type();
    cv::Mat up;
    cv::flip(p, up, 0);  // GL rows run bottom-up
    flipped.push_back(up.isContinuous() ? up : up.clone());
  }
  patterns_ = std::move(flipped);
}

ShowResult DisplayProjector::Show(int index) {
  STRIA_CHECK(index >= 0 && index < NumLoaded()) << index << " of " << NumLoaded();
  const cv::Mat& p = patterns_[static_cast<size_t>(index)];
  glfwMakeContextCurrent(window_->window);
  glRasterPos2i(-1, -1);  // identity matrices: the bottom-left corner of the window
  glDrawPixels(p.cols, p.rows, p.channels() == 1 ? GL_LUMINANCE : GL_BGR, GL_UNSIGNED_BYTE, p.data);
  glfwSwapBuffers(window_->window);
  glFinish();
  glfwPollEvents();
  if (glfwWindowShouldClose(window_->window)) {
    ThrowInputError("display output " + options_.output, "the projector window was closed", "Start the scan again");
  }
  ShowResult result;
  result.pattern = index;
  result.shown_at_ns = clock_->NowNs();
  result.source = ShowTimeSource::kAfterSubmit;
  return result;
}

}  // namespace stria
