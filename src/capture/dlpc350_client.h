// Request/reply exchanges with a DLPC350 over any HidTransport: sequence numbers, waiting for the ACK or the
// data, and the robustness the real link needs (hardware-io.md §2.4): zero-length packets are skipped (the f_hid
// gadget sends one after every IN report), replies with another sequence number are stale leftovers and skipped,
// anything already queued is drained before a request, a NACK or a missing reply is an InputError naming the
// device and the command.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "capture/dlpc350_protocol.h"
#include "capture/hid_transport.h"

namespace stria {

struct Dlpc350ClientOptions {
  int reply_timeout_ms = 2000;  // per read, ms (TI's own tools wait 2000 ms)
  int max_skipped_reports = 8;  // zero-length or stale reports tolerated per exchange before giving up
  // Skip replies whose sequence number differs from the request's. TI's code does not check the echo; verify on
  // the station that the firmware echoes it (docs/devices.md checklist) before relying on it, else turn it off.
  bool match_sequence = true;

  std::string Check() const;
};

class Dlpc350Client {
 public:
  // `transport` must outlive the client.
  Dlpc350Client(HidTransport* transport, const Dlpc350ClientOptions& options = {});

  // Sends a write and waits for its ACK. InputError on NACK, on no reply, or when the device is gone.
  void Write(const dlpc350::Request& request);
  // Sends a read and returns its data. InputError as for Write.
  std::vector<uint8_t> Read(const dlpc350::Request& request);

  const std::string& name() const { return name_; }

 private:
  dlpc350::Reply Exchange(const dlpc350::Request& request);

  HidTransport* transport_;
  Dlpc350ClientOptions options_;
  std::string name_;
  uint8_t sequence_ = 0;
};

}  // namespace stria
