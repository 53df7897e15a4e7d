#include "capture/hid_transport.h"

#include <utility>

#include "util/error.h"

namespace stria {

FakeHidTransport::FakeHidTransport(Handler handler, std::string name)
    : handler_(std::move(handler)), name_(std::move(name)) {}

void FakeHidTransport::Write(const dlpc350::Report& report) {
  if (unplugged_) ThrowInputError(name_, "the device was unplugged", "Reconnect the projector and start again");
  if (!assembler_.Feed(report)) return;
  dlpc350::ParsedRequest request;
  STRIA_CHECK(dlpc350::ParseRequest(assembler_.message(), &request)) << "message without a command";
  requests_.push_back(request);
  const FakeHidResponse response = handler_(request);
  if (!request.read && !request.reply_wanted) return;

  Fault fault = Fault::kNack;
  bool faulty = false;
  if (!faults_.empty()) {
    fault = faults_.front();
    faults_.pop_front();
    faulty = true;
  }
  if (faulty && fault == Fault::kUnplug) {
    unplugged_ = true;
    ThrowInputError(name_, "the device was unplugged", "Reconnect the projector and start again");
  }
  if (faulty && fault == Fault::kNoReply) return;
  if (faulty && fault == Fault::kZeroLengthFirst) pending_.push_back({dlpc350::Report{}, 0});
  if (faulty && fault == Fault::kStaleFirst) {
    dlpc350::Report stale = have_last_reply_ ? last_reply_ : dlpc350::Report{};
    stale[1] = static_cast<uint8_t>(request.sequence - 1);
    pending_.push_back({stale, dlpc350::kReportBytes});
  }
  const bool nack = response.nack || (faulty && fault == Fault::kNack);
  for (const dlpc350::Report& reply : dlpc350::EncodeReply(request.sequence, request.read, nack,
                                                           request.read ? response.data : std::vector<uint8_t>{})) {
    pending_.push_back({reply, dlpc350::kReportBytes});
    if (zlp_after_each_) pending_.push_back({dlpc350::Report{}, 0});
    last_reply_ = reply;
    have_last_reply_ = true;
  }
}

int FakeHidTransport::Read(dlpc350::Report* report, int /*timeout_ms*/) {
  ++reads_;
  if (unplugged_) ThrowInputError(name_, "the device was unplugged", "Reconnect the projector and start again");
  if (pending_.empty()) return -1;
  const Pending next = pending_.front();
  pending_.pop_front();
  *report = next.report;
  return next.size;
}

}  // namespace stria
