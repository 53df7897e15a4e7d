// The time base of capture: CLOCK_MONOTONIC in nanoseconds, the clock V4L2 stamps buffers with
// (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) and the clock projectors report "shown at" times in. Injected, so that the
// fake camera, a fake projector and the sync policies run on one virtual clock in tests, deterministically.
#pragma once

#include <cstdint>

namespace stria {

class Clock {
 public:
  virtual ~Clock() = default;
  // Nanoseconds on CLOCK_MONOTONIC (or the virtual equivalent).
  virtual int64_t NowNs() const = 0;
  // Waits `ns` nanoseconds (a virtual clock advances instead of waiting).
  virtual void SleepNs(int64_t ns) = 0;
};

// The real CLOCK_MONOTONIC.
class MonotonicClock final : public Clock {
 public:
  int64_t NowNs() const override;
  void SleepNs(int64_t ns) override;
};

// A clock that moves only when told: SleepNs and Advance add to it. Not thread-safe.
class VirtualClock final : public Clock {
 public:
  explicit VirtualClock(int64_t start_ns = 1'000'000'000) : now_ns_(start_ns) {}
  int64_t NowNs() const override { return now_ns_; }
  void SleepNs(int64_t ns) override { Advance(ns); }
  void Advance(int64_t ns) { now_ns_ += ns > 0 ? ns : 0; }

 private:
  int64_t now_ns_;
};

}  // namespace stria
