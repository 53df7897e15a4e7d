// Moving 64-byte HID reports to and from a USB projector controller (the DLPC350), behind an interface so that
// the same request/reply logic (capture/dlpc350_client.h) runs against libusb, a scripted fake and the QEMU gadget.
#pragma once

#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "capture/dlpc350_protocol.h"

namespace stria {

class HidTransport {
 public:
  virtual ~HidTransport() = default;
  // The device for messages: "usb 0451:6401 (bus 1, device 4)".
  virtual std::string Name() const = 0;
  // Sends one report. Throws InputError naming the device when it is gone or the transfer fails.
  virtual void Write(const dlpc350::Report& report) = 0;
  // Waits up to `timeout_ms` (0 = only what is already there) for one IN report. Returns the number of bytes
  // received (0 for a zero-length packet; the rest of *report is then zero) or -1 when the time ran out.
  // Throws InputError naming the device when it is gone.
  virtual int Read(dlpc350::Report* report, int timeout_ms) = 0;
};

// What a fake device answers to one request.
struct FakeHidResponse {
  bool nack = false;
  std::vector<uint8_t> data;  // for reads
};

// A scripted device for tests: reassembles the reports written to it into requests, asks `handler` for the
// answer and queues the reply reports, to be read back immediately (no time passes: a read with nothing queued
// is a timeout). Faults apply to the replies of the next requests, one per request, in the order injected.
class FakeHidTransport final : public HidTransport {
 public:
  using Handler = std::function<FakeHidResponse(const dlpc350::ParsedRequest&)>;
  enum class Fault {
    kNack,             // the reply carries the NACK bit
    kNoReply,          // the reply is lost (the host's read times out)
    kZeroLengthFirst,  // a zero-length packet comes before the reply
    kStaleFirst,       // a reply with an older sequence number comes before the reply
    kUnplug,           // the device disappears: this and every later transfer throws InputError
  };

  explicit FakeHidTransport(Handler handler, std::string name = "fake usb 0451:6401");
  std::string Name() const override { return name_; }
  void Write(const dlpc350::Report& report) override;
  int Read(dlpc350::Report* report, int timeout_ms) override;

  void InjectFault(Fault fault) { faults_.push_back(fault); }
  // Like the f_hid gadget: a zero-length packet after every reply report.
  void set_zero_length_after_each_report(bool on) { zlp_after_each_ = on; }
  // Queues a report nobody asked for (a leftover of an earlier exchange).
  void QueueUnsolicited(const dlpc350::Report& report) { pending_.push_back({report, 64}); }

  // Every request the device received, in order.
  const std::vector<dlpc350::ParsedRequest>& requests() const { return requests_; }
  int reads() const { return reads_; }

 private:
  struct Pending {
    dlpc350::Report report;
    int size;
  };
  Handler handler_;
  std::string name_;
  dlpc350::MessageAssembler assembler_;
  std::deque<Fault> faults_;
  std::deque<Pending> pending_;
  std::vector<dlpc350::ParsedRequest> requests_;
  dlpc350::Report last_reply_{};
  bool have_last_reply_ = false;
  bool zlp_after_each_ = false;
  bool unplugged_ = false;
  int reads_ = 0;
};

}  // namespace stria
