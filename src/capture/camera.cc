#include "capture/camera.h"

#include "util/error.h"
#include "util/image_io.h"

namespace stria {

ReplayCamera::ReplayCamera(const Session& session, int view) : session_(session) {
  for (const FrameRecord& frame : session_.manifest().frames) {
    if (frame.view == view) frames_.push_back(frame);
  }
  if (frames_.empty()) {
    ThrowInputError(session_.folder(), "has no frames of view " + std::to_string(view) + " to replay",
                    "Choose a view the session recorded");
  }
}

CameraInfo ReplayCamera::Info() const { return session_.manifest().camera; }

CapturedFrame ReplayCamera::Next() {
  if (next_ >= frames_.size()) {
    ThrowInputError(session_.folder(), "replay has no more frames",
                    "The view has " + std::to_string(frames_.size()) + " frames");
  }
  const FrameRecord& frame = frames_[next_];
  const CameraInfo& camera = session_.manifest().camera;
  CapturedFrame captured;
  captured.image =
      ReadImage(session_.FramePath(frame), {camera.width, camera.height, camera.bit_depth, camera.channels});
  captured.timestamp_ns = frame.timestamp_ns;
  captured.sequence = static_cast<int64_t>(next_);
  ++next_;
  return captured;
}

}  // namespace stria
