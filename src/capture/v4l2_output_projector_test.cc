#include "capture/v4l2_output_projector.h"

#include <linux/videodev2.h>
#include <poll.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "util/error.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

constexpr int kDeviceFd = 3;

// A V4L2 output node as drivers behave (vb2, vivid's output): S_FMT adjusts to the one size it supports with
// padded rows; REQBUFS gives 2-4 buffers; QBUF queues, the display takes the oldest queued buffer at each Tick()
// (a frame period) and hands it back (DQBUF, POLLOUT); STREAMOFF returns every buffer. Thread-safe: the projector
// feeds it from its own thread. Tick() waits until every buffer is queued (a display slower than the host), so
// the test is deterministic in what it shows, not in when.
class FakeOutputIo final : public V4l2Io {
 public:
  struct Options {
    bool is_output = true;
    std::vector<uint32_t> formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV};
    int width = 160;
    int height = 120;
    int row_padding = 32;  // bytes beyond width * bytes per pixel
  };
  explicit FakeOutputIo(Options options) : options_(options) {}

  int Open(const std::string& path, int) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (path != "/dev/video1") return -ENOENT;
    ++open_;
    return kDeviceFd;
  }
  int Close(int fd) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (fd == kDeviceFd) {
      --open_;
    } else {
      events_.erase(fd);
    }
    return 0;
  }
  int Ioctl(int fd, unsigned long request, void* arg) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (fd != kDeviceFd) return -EBADF;
    if (gone_) return -ENODEV;
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* cap = static_cast<v4l2_capability*>(arg);
        std::strcpy(reinterpret_cast<char*>(cap->card), "fake output");
        cap->device_caps = (options_.is_output ? V4L2_CAP_VIDEO_OUTPUT : V4L2_CAP_VIDEO_CAPTURE) | V4L2_CAP_STREAMING;
        cap->capabilities = cap->device_caps | V4L2_CAP_DEVICE_CAPS;
        return 0;
      }
      case VIDIOC_ENUM_FMT: {
        auto* desc = static_cast<v4l2_fmtdesc*>(arg);
        if (desc->type != V4L2_BUF_TYPE_VIDEO_OUTPUT || desc->index >= options_.formats.size()) return -EINVAL;
        desc->pixelformat = options_.formats[desc->index];
        return 0;
      }
      case VIDIOC_S_FMT: {
        auto* fmt = static_cast<v4l2_format*>(arg);
        if (fmt->type != V4L2_BUF_TYPE_VIDEO_OUTPUT) return -EINVAL;
        if (!buffers_.empty()) return -EBUSY;
        fourcc_ = fmt->fmt.pix.pixelformat;
        int bpp = fourcc_ == V4L2_PIX_FMT_YUYV ? 2 : 1;
        if (fourcc_ == V4L2_PIX_FMT_RGB24 || fourcc_ == V4L2_PIX_FMT_BGR24) bpp = 3;
        if (fourcc_ == V4L2_PIX_FMT_XBGR32) bpp = 4;
        fmt->fmt.pix.width = static_cast<uint32_t>(options_.width);
        fmt->fmt.pix.height = static_cast<uint32_t>(options_.height);
        fmt->fmt.pix.bytesperline = static_cast<uint32_t>(options_.width * bpp + options_.row_padding);
        fmt->fmt.pix.sizeimage = fmt->fmt.pix.bytesperline * fmt->fmt.pix.height;
        sizeimage_ = fmt->fmt.pix.sizeimage;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* request_buffers = static_cast<v4l2_requestbuffers*>(arg);
        if (streaming_) return -EBUSY;
        if (request_buffers->count == 0) {
          buffers_.clear();
          return 0;
        }
        request_buffers->count = std::clamp<uint32_t>(request_buffers->count, 2, 4);
        buffers_.assign(request_buffers->count, std::vector<uint8_t>(sizeimage_, 0));
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* buffer = static_cast<v4l2_buffer*>(arg);
        if (buffer->index >= buffers_.size()) return -EINVAL;
        buffer->length = static_cast<uint32_t>(sizeimage_);
        buffer->m.offset = buffer->index * 4096;
        return 0;
      }
      case VIDIOC_QBUF: {
        auto* buffer = static_cast<v4l2_buffer*>(arg);
        if (buffer->index >= buffers_.size()) return -EINVAL;
        queued_.push_back(buffer->index);
        changed_.notify_all();
        return 0;
      }
      case VIDIOC_DQBUF: {
        auto* buffer = static_cast<v4l2_buffer*>(arg);
        if (done_.empty()) return -EAGAIN;
        buffer->index = done_.front();
        done_.pop_front();
        return 0;
      }
      case VIDIOC_STREAMON:
        if (queued_.size() < 2) return -EINVAL;
        streaming_ = true;
        return 0;
      case VIDIOC_STREAMOFF:
        streaming_ = false;
        queued_.clear();
        done_.clear();
        return 0;
      default:
        return -ENOTTY;
    }
  }
  void* Mmap(size_t length, int fd, int64_t offset, int* error) override {
    std::lock_guard<std::mutex> lock(mutex_);
    const size_t index = static_cast<size_t>(offset / 4096);
    if (fd != kDeviceFd || index >= buffers_.size() || length > buffers_[index].size()) {
      *error = -EINVAL;
      return nullptr;
    }
    ++mappings_;
    *error = 0;
    return buffers_[index].data();
  }
  int Munmap(void*, size_t) override {
    std::lock_guard<std::mutex> lock(mutex_);
    --mappings_;
    return 0;
  }
  int Poll(pollfd* fds, size_t count, int timeout_ms) override {
    std::unique_lock<std::mutex> lock(mutex_);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (true) {
      int ready = 0;
      for (size_t i = 0; i < count; ++i) {
        fds[i].revents = 0;
        if (fds[i].fd == kDeviceFd) {
          if (gone_) {
            fds[i].revents = POLLERR | POLLHUP;
          } else if (streaming_ && !done_.empty()) {
            fds[i].revents = fds[i].events & POLLOUT;
          }
        } else if (events_.count(fds[i].fd) != 0 && events_[fds[i].fd] > 0) {
          fds[i].revents = fds[i].events & POLLIN;
        }
        ready += fds[i].revents != 0;
      }
      if (ready > 0) return ready;
      if (changed_.wait_until(lock, deadline) == std::cv_status::timeout) return 0;
    }
  }
  int EventFd() override {
    std::lock_guard<std::mutex> lock(mutex_);
    events_[next_event_fd_] = 0;
    return next_event_fd_++;
  }
  int64_t Write(int fd, const void* data, size_t size) override {
    std::lock_guard<std::mutex> lock(mutex_);
    uint64_t value = 0;
    std::memcpy(&value, data, sizeof(value));
    events_[fd] += value;
    changed_.notify_all();
    return static_cast<int64_t>(size);
  }
  int64_t Read(int fd, void* data, size_t size) override {
    std::lock_guard<std::mutex> lock(mutex_);
    if (events_[fd] == 0) return -EAGAIN;
    std::memcpy(data, &events_[fd], sizeof(uint64_t));
    events_[fd] = 0;
    return static_cast<int64_t>(size);
  }
  std::vector<std::string> ListFolder(const std::string&) override { return {}; }
  std::string ResolveLink(const std::string&) override { return {}; }

  // One frame period of the display: waits (at most 200 ms) until every buffer is queued, then shows the oldest
  // and hands it back. Returns false when nothing was queued.
  bool Tick() {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait_for(lock, std::chrono::milliseconds(200),
                      [&] { return streaming_ && queued_.size() == buffers_.size(); });
    if (!streaming_ || queued_.empty()) return false;
    const uint32_t index = queued_.front();
    queued_.pop_front();
    displayed_.push_back(buffers_[index]);
    done_.push_back(index);
    changed_.notify_all();
    return true;
  }
  void SetGone() {
    std::lock_guard<std::mutex> lock(mutex_);
    gone_ = true;
    changed_.notify_all();
  }
  std::vector<std::vector<uint8_t>> displayed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return displayed_;
  }
  int open_descriptors() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return open_ + static_cast<int>(events_.size());
  }
  int mappings() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return mappings_;
  }
  int buffers() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(buffers_.size());
  }
  bool streaming() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return streaming_;
  }

 private:
  Options options_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  uint32_t fourcc_ = 0;
  size_t sizeimage_ = 0;
  std::vector<std::vector<uint8_t>> buffers_;
  std::deque<uint32_t> queued_;
  std::deque<uint32_t> done_;
  std::vector<std::vector<uint8_t>> displayed_;
  std::map<int, uint64_t> events_;
  int next_event_fd_ = 10;
  int open_ = 0;
  int mappings_ = 0;
  bool streaming_ = false;
  bool gone_ = false;
};

// The luma plane of a displayed buffer.
cv::Mat Luma(const std::vector<uint8_t>& bytes, const std::string& fourcc, int width, int height, int bytesperline) {
  cv::Mat image(height, width, CV_8UC1);
  const int step = fourcc == "YUYV" ? 2 : 1;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) image.at<uint8_t>(y, x) = bytes[static_cast<size_t>(y) * bytesperline + step * x];
  }
  return image;
}

std::vector<cv::Mat> NoisePatterns(int count, int width, int height) {
  cv::RNG rng(7);
  std::vector<cv::Mat> patterns;
  for (int i = 0; i < count; ++i) {
    cv::Mat image(height, width, CV_8UC1);
    rng.fill(image, cv::RNG::UNIFORM, 0, 256);
    patterns.push_back(image);
  }
  return patterns;
}

V4l2OutputProjectorOptions Options(const std::string& fourcc) {
  V4l2OutputProjectorOptions options;
  options.device = "/dev/video1";
  options.width = 170;  // the fake gives 160x120
  options.height = 125;
  options.pixel_formats = {fourcc};
  options.num_buffers = 3;
  return options;
}

class V4l2OutputProjectorFormatTest : public ::testing::TestWithParam<std::string> {};

// Every displayed frame is one of the patterns pixel for pixel; after Show(k) returns, at most num_buffers - 1
// frames of earlier patterns are displayed (the queue ahead of it), then never an earlier pattern again; the
// queue never runs dry while the display keeps ticking; everything is released at the end.
TEST_P(V4l2OutputProjectorFormatTest, ShowsEachPatternExactlyAndKeepsTheQueueFull) {
  const std::string fourcc = GetParam();
  FakeOutputIo io({});
  constexpr int kPatterns = 6;
  std::vector<size_t> displayed_at_return;
  std::vector<ShowResult> shows;
  int bytesperline = 0;
  {
    V4l2OutputProjector projector(Options(fourcc), &io, nullptr);
    EXPECT_EQ(projector.Info().width, 160);
    EXPECT_EQ(projector.Info().height, 120);
    EXPECT_THAT(projector.Info().id, HasSubstr("fake output"));
    EXPECT_EQ(projector.fourcc(), fourcc);
    bytesperline = projector.bytesperline();
    EXPECT_EQ(bytesperline, 160 * (fourcc == "YUYV" ? 2 : 1) + 32);
    projector.Load(NoisePatterns(kPatterns, 160, 120));
    EXPECT_EQ(projector.NumLoaded(), kPatterns);

    std::atomic<bool> stop{false};
    std::thread display([&] {
      while (!stop) io.Tick();
    });
    for (int k = 0; k < kPatterns; ++k) {
      shows.push_back(projector.Show(k));
      displayed_at_return.push_back(io.displayed().size());
      // Let the display run a few frames on this pattern.
      while (io.displayed().size() < displayed_at_return.back() + 5) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    }
    stop = true;
    display.join();
    EXPECT_GT(projector.requeued_buffers(), 0);
  }
  EXPECT_EQ(io.open_descriptors(), 0);
  EXPECT_EQ(io.mappings(), 0);
  EXPECT_EQ(io.buffers(), 0);
  EXPECT_FALSE(io.streaming());

  const std::vector<cv::Mat> patterns = NoisePatterns(kPatterns, 160, 120);
  const std::vector<std::vector<uint8_t>> displayed = io.displayed();
  std::vector<int> ids;
  for (const auto& bytes : displayed) {
    const cv::Mat luma = Luma(bytes, fourcc, 160, 120, bytesperline);
    int id = -1;
    for (int k = 0; k < kPatterns; ++k) {
      if (cv::countNonZero(luma != patterns[k]) == 0) id = k;
    }
    ASSERT_GE(id, 0) << "displayed frame " << ids.size() << " is none of the patterns pixel for pixel";
    if (fourcc == "YUYV") {  // chroma: neutral everywhere
      int off = 0;
      for (int y = 0; y < 120; ++y) {
        for (int x = 0; x < 160; ++x) off += bytes[static_cast<size_t>(y) * bytesperline + 2 * x + 1] != 128;
      }
      ASSERT_EQ(off, 0);
    }
    ids.push_back(id);
  }
  for (size_t i = 1; i < ids.size(); ++i) EXPECT_LE(ids[i - 1], ids[i]) << "frame " << i;
  for (int k = 0; k < kPatterns; ++k) {
    EXPECT_EQ(shows[k].pattern, k);
    EXPECT_EQ(shows[k].source, ShowTimeSource::kAfterSubmit);
    if (k > 0) {
      EXPECT_GE(shows[k].shown_at_ns, shows[k - 1].shown_at_ns);
    }
    // At most num_buffers - 1 = 2 earlier frames after Show(k) returned.
    for (size_t i = displayed_at_return[k] + 2; i < ids.size(); ++i) {
      ASSERT_GE(ids[i], k) << "frame " << i << " shows pattern " << ids[i] << " after Show(" << k << ")";
    }
    EXPECT_GE(std::count(ids.begin(), ids.end(), k), 3) << "pattern " << k;
  }
}

INSTANTIATE_TEST_SUITE_P(Formats, V4l2OutputProjectorFormatTest, ::testing::Values("GREY", "YUYV"));

TEST(V4l2OutputProjectorTest, ColourPatternsAreWrittenAsTheirGrey) {
  FakeOutputIo io({});
  V4l2OutputProjector projector(Options("GREY"), &io, nullptr);
  cv::Mat colour(120, 160, CV_8UC3, cv::Scalar(255, 255, 255));  // white in BGR is white in grey
  colour(cv::Rect(0, 0, 80, 120)).setTo(cv::Scalar(0, 0, 0));
  projector.Load({colour});
  std::atomic<bool> stop{false};
  projector.Show(0);
  std::thread display([&] {
    while (!stop) io.Tick();
  });
  while (io.displayed().empty()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  stop = true;
  display.join();
  const cv::Mat luma = Luma(io.displayed()[0], "GREY", 160, 120, projector.bytesperline());
  EXPECT_EQ(luma.at<uint8_t>(60, 10), 0);
  EXPECT_EQ(luma.at<uint8_t>(60, 150), 255);
}

// With `colour`, colour patterns are written in an RGB format, byte for byte in its channel order; grey
// patterns on it get equal channels; an output (or a list) without an RGB format is refused, naming it.
TEST(V4l2OutputProjectorTest, ColourPatternsAreShownInColourOnAnRgbFormat) {
  struct Case {
    uint32_t fourcc;
    const char* name;
    int bytes_per_pixel;
    int red, green, blue;  // byte offsets in a pixel
  };
  for (const Case& c : {Case{V4L2_PIX_FMT_RGB24, "RGB3", 3, 0, 1, 2}, Case{V4L2_PIX_FMT_BGR24, "BGR3", 3, 2, 1, 0},
                        Case{V4L2_PIX_FMT_XBGR32, "XR24", 4, 2, 1, 0}}) {
    SCOPED_TRACE(c.name);
    FakeOutputIo::Options fake;
    fake.formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_YUYV, c.fourcc};
    FakeOutputIo io(fake);
    V4l2OutputProjectorOptions options = Options("GREY");
    options.pixel_formats = {"GREY", "YUYV", "RGB3", "BGR3", "XR24"};
    options.colour = true;
    V4l2OutputProjector projector(options, &io, nullptr);
    EXPECT_EQ(projector.fourcc(), c.name);  // GREY and YUYV are skipped for colour
    cv::Mat colour(120, 160, CV_8UC3);
    cv::RNG rng(3);
    rng.fill(colour, cv::RNG::UNIFORM, 0, 256);
    cv::Mat grey(120, 160, CV_8UC1);
    rng.fill(grey, cv::RNG::UNIFORM, 0, 256);
    projector.Load({colour, grey});
    projector.Show(0);
    std::atomic<bool> stop{false};
    std::thread display([&] {
      while (!stop) io.Tick();
    });
    for (int k = 0; k < 2; ++k) {
      if (k > 0) projector.Show(k);
      // The display shows the queue ahead of pattern k first: wait until pattern k's bytes are displayed.
      const cv::Mat& expected = k == 0 ? colour : grey;
      const auto matches = [&](const std::vector<uint8_t>& bytes) {
        for (int y = 0; y < 120; ++y) {
          for (int x = 0; x < 160; ++x) {
            const uint8_t* pixel = bytes.data() + static_cast<size_t>(y) * projector.bytesperline() +
                                   static_cast<size_t>(c.bytes_per_pixel) * x;
            const cv::Vec3b bgr = k == 0 ? expected.at<cv::Vec3b>(y, x)
                                         : cv::Vec3b::all(expected.at<uint8_t>(y, x));
            if (pixel[c.red] != bgr[2] || pixel[c.green] != bgr[1] || pixel[c.blue] != bgr[0]) return false;
          }
        }
        return true;
      };
      bool found = false;
      for (int attempt = 0; attempt < 5000 && !found; ++attempt) {
        const std::vector<std::vector<uint8_t>> shown = io.displayed();
        found = !shown.empty() && matches(shown.back());
        if (!found) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      EXPECT_TRUE(found) << "pattern " << k << " never displayed exactly";
    }
    stop = true;
    display.join();
  }
  // Only grey formats: refused, naming the device and what it offers.
  {
    FakeOutputIo io({});
    V4l2OutputProjectorOptions options = Options("GREY");
    options.pixel_formats = {"GREY", "YUYV", "RGB3"};
    options.colour = true;
    try {
      V4l2OutputProjector projector(options, &io, nullptr);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("/dev/video1: colour patterns (colour stripes) need an RGB output format, but "
                                      "it offers none of those asked for (it has: GREY YUYV)"));
      EXPECT_THAT(e.what(), HasSubstr("or project Gray code"));
    }
  }
  // A list without an RGB format.
  {
    FakeOutputIo::Options fake;
    fake.formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_RGB24};
    FakeOutputIo io(fake);
    V4l2OutputProjectorOptions options = Options("GREY");
    options.colour = true;
    try {
      V4l2OutputProjector projector(options, &io, nullptr);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("projector.pixel_formats names none (RGB3, BGR3, XR24) (it has: GREY RGB3)"));
      EXPECT_THAT(e.what(), HasSubstr("Add RGB3, BGR3 or XR24 to projector.pixel_formats"));
    }
  }
}

TEST(V4l2OutputProjectorTest, BadDevicesAndOptionsGiveClearMessages) {
  {
    FakeOutputIo io({});
    V4l2OutputProjectorOptions options = Options("GREY");
    options.device = "/dev/video9";
    try {
      V4l2OutputProjector projector(options, &io, nullptr);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("/dev/video9: cannot open the video output: ENOENT"));
      EXPECT_THAT(e.what(), HasSubstr("stria devices"));
    }
  }
  {
    FakeOutputIo::Options fake;
    fake.is_output = false;
    FakeOutputIo io(fake);
    try {
      V4l2OutputProjector projector(Options("GREY"), &io, nullptr);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("/dev/video1: is not a video output node"));
    }
    EXPECT_EQ(io.open_descriptors(), 0);
  }
  {
    FakeOutputIo::Options fake;
    fake.formats = {V4L2_PIX_FMT_RGB24};
    FakeOutputIo io(fake);
    try {
      V4l2OutputProjector projector(Options("GREY"), &io, nullptr);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("offers none of the pixel formats asked for (it has: RGB3)"));
    }
  }
  {
    V4l2OutputProjectorOptions options = Options("MJPG");
    EXPECT_THAT(options.Check(), HasSubstr("pixel format 'MJPG' cannot be written"));
    options = Options("GREY");
    options.num_buffers = 1;
    EXPECT_THAT(options.Check(), HasSubstr("num_buffers"));
  }
  {
    FakeOutputIo io({});
    V4l2OutputProjector projector(Options("GREY"), &io, nullptr);
    EXPECT_THROW(projector.Load({cv::Mat(100, 100, CV_8UC1)}), InternalError);
  }
}

TEST(V4l2OutputProjectorTest, UnpluggedOrStalledOutputEndsTheShowWithAMessage) {
  {
    FakeOutputIo io({});
    V4l2OutputProjector projector(Options("GREY"), &io, nullptr);
    projector.Load(NoisePatterns(2, 160, 120));
    projector.Show(0);
    io.SetGone();
    try {
      projector.Show(1);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("/dev/video1: output disconnected (ENODEV)"));
      EXPECT_THAT(e.what(), HasSubstr("Reconnect it"));
    }
    EXPECT_THROW(projector.Show(0), InputError);  // stays an error
  }
  {
    FakeOutputIo io({});
    V4l2OutputProjectorOptions options = Options("GREY");
    options.show_timeout_ms = 100;
    V4l2OutputProjector projector(options, &io, nullptr);
    projector.Load(NoisePatterns(2, 160, 120));
    projector.Show(0);  // starts the stream; nothing ticks the display
    try {
      projector.Show(1);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), HasSubstr("/dev/video1: the output took no buffer within 100 ms (it stalled)"));
    }
  }
}

}  // namespace
}  // namespace stria
