#include "capture/dlpc350_client.h"

#include "util/error.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {

std::string Dlpc350ClientOptions::Check() const {
  STRIA_CHECK_OPTION_GT(reply_timeout_ms, 0);
  STRIA_CHECK_OPTION_GE(max_skipped_reports, 0);
  return {};
}

Dlpc350Client::Dlpc350Client(HidTransport* transport, const Dlpc350ClientOptions& options)
    : transport_(transport), options_(options) {
  STRIA_CHECK(transport_ != nullptr);
  ThrowIfInvalid(options_, "Dlpc350ClientOptions");
  name_ = transport_->Name();
}

void Dlpc350Client::Write(const dlpc350::Request& request) {
  STRIA_CHECK(!request.read);
  Exchange(request);
}

std::vector<uint8_t> Dlpc350Client::Read(const dlpc350::Request& request) {
  STRIA_CHECK(request.read);
  return Exchange(request).data;
}

dlpc350::Reply Dlpc350Client::Exchange(const dlpc350::Request& request) {
  const std::string what = dlpc350::CommandName(request.command);
  // Leftovers of an earlier exchange (a late reply, a ZLP) would be taken for this one's reply.
  dlpc350::Report report{};
  int drained = 0;
  while (transport_->Read(&report, 0) >= 0 && drained < 64) ++drained;
  if (drained > 0) STRIA_LOG(Debug) << name_ << ": drained " << drained << " stale reports before " << what;

  sequence_ = static_cast<uint8_t>(sequence_ == 255 ? 1 : sequence_ + 1);
  for (const dlpc350::Report& out : dlpc350::EncodeRequest(request, sequence_, true)) transport_->Write(out);

  dlpc350::MessageAssembler assembler;
  int skipped = 0;
  while (true) {
    const int n = transport_->Read(&report, options_.reply_timeout_ms);
    if (n < 0) {
      ThrowInputError(name_, "no reply to " + what + " within " + std::to_string(options_.reply_timeout_ms) + " ms",
                      "Check that the projector is powered and its USB cable is plugged in; if it is, power-cycle it");
    }
    if (n == 0 || (!assembler.Feed(report.data(), static_cast<size_t>(n)))) {
      if (n == 0 && ++skipped > options_.max_skipped_reports) {
        ThrowInputError(name_, "only empty reports in reply to " + what, "Power-cycle the projector");
      }
      continue;
    }
    dlpc350::Reply reply = dlpc350::ParseReply(assembler.message());
    if (options_.match_sequence && reply.sequence != sequence_) {
      STRIA_LOG(Debug) << name_ << ": skipped a stale reply (sequence " << int{reply.sequence} << ", expected "
                       << int{sequence_} << ")";
      if (++skipped > options_.max_skipped_reports) {
        ThrowInputError(name_, "replies to " + what + " carry the wrong sequence number",
                        "Power-cycle the projector; if it persists set match_sequence: false in the station file");
      }
      continue;
    }
    if (reply.nack) {
      ThrowInputError(name_, "the projector refused " + what + " (NACK)",
                      "Check the value, and that the command is allowed now (most settings are refused while a "
                      "pattern sequence runs: stop it first)");
    }
    return reply;
  }
}

}  // namespace stria
