#include "capture/dlpc350_client.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "capture/dlpc350_model.h"
#include "capture/hid_transport.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

struct Rig {
  Dlpc350Model model;
  FakeHidTransport transport{[this](const dlpc350::ParsedRequest& r) { return model.Handle(r); }};
  Dlpc350Client client{&transport};
};

TEST(Dlpc350Client, WritesAndReadsWithIncreasingSequence) {
  Rig rig;
  rig.client.Write(dlpc350::LedCurrentRequest(1, 2, 3));
  EXPECT_THAT(rig.client.Read(dlpc350::GetVersionRequest()), ElementsAre(0x01, 0x00, 0x04, 0x03));
  ASSERT_EQ(rig.transport.requests().size(), 2u);
  EXPECT_EQ(rig.transport.requests()[0].sequence, 1);
  EXPECT_TRUE(rig.transport.requests()[0].reply_wanted);
  EXPECT_EQ(rig.transport.requests()[1].sequence, 2);
  EXPECT_TRUE(rig.transport.requests()[1].read);
  EXPECT_EQ(rig.model.led_current[2], 3);
}

TEST(Dlpc350Client, SkipsZeroLengthAndStaleReports) {
  Rig rig;
  rig.transport.set_zero_length_after_each_report(true);  // the f_hid gadget's behaviour
  for (int i = 0; i < 5; ++i) EXPECT_EQ(rig.client.Read(dlpc350::GetVersionRequest()).size(), 4u);
  rig.transport.InjectFault(FakeHidTransport::Fault::kZeroLengthFirst);
  rig.client.Write(dlpc350::LedCurrentRequest(9, 9, 9));
  rig.transport.InjectFault(FakeHidTransport::Fault::kStaleFirst);
  EXPECT_EQ(rig.client.Read(dlpc350::StatusRequest(dlpc350::Command::kStatusMain)).size(), 1u);
  // A leftover report queued before a request is drained, not taken for the reply.
  dlpc350::Report leftover = dlpc350::EncodeReply(200, true, true, {0xEE})[0];
  rig.transport.QueueUnsolicited(leftover);
  EXPECT_THAT(rig.client.Read(dlpc350::GetVersionRequest()), ElementsAre(0x01, 0x00, 0x04, 0x03));
}

TEST(Dlpc350Client, LongRepliesAreReassembled) {
  std::vector<uint8_t> big(150);
  for (size_t i = 0; i < big.size(); ++i) big[i] = static_cast<uint8_t>(i * 7);
  FakeHidTransport transport([&big](const dlpc350::ParsedRequest&) { return FakeHidResponse{false, big}; });
  transport.set_zero_length_after_each_report(true);
  Dlpc350Client client(&transport);
  EXPECT_EQ(client.Read(dlpc350::GetVersionRequest()), big);
}

TEST(Dlpc350Client, NackTimeoutAndUnplugAreInputErrorsNamingTheDevice) {
  Rig rig;
  rig.transport.InjectFault(FakeHidTransport::Fault::kNack);
  EXPECT_EQ(InputErrorText([&] { rig.client.Write(dlpc350::DisplayModeRequest(dlpc350::DisplayMode::kPattern)); }),
            "fake usb 0451:6401: the projector refused DISP_MODE (0x1A1B) (NACK). Check the value, and that the "
            "command is allowed now (most settings are refused while a pattern sequence runs: stop it first)");
  rig.transport.InjectFault(FakeHidTransport::Fault::kNoReply);
  EXPECT_EQ(InputErrorText([&] { rig.client.Read(dlpc350::GetVersionRequest()); }),
            "fake usb 0451:6401: no reply to GET_VERSION (0x0205) within 2000 ms. Check that the projector is "
            "powered and its USB cable is plugged in; if it is, power-cycle it");
  // The next exchange works again.
  EXPECT_EQ(rig.client.Read(dlpc350::GetVersionRequest()).size(), 4u);
  // A command the device does not know is refused.
  EXPECT_THAT(InputErrorText([&] {
                rig.client.Write(dlpc350::Request{0x7777, false, {}});
              }),
              HasSubstr("refused 0x7777 (NACK)"));
  rig.transport.InjectFault(FakeHidTransport::Fault::kUnplug);
  EXPECT_EQ(InputErrorText([&] { rig.client.Write(dlpc350::LedCurrentRequest(1, 1, 1)); }),
            "fake usb 0451:6401: the device was unplugged. Reconnect the projector and start again");
  EXPECT_THAT(InputErrorText([&] { rig.client.Read(dlpc350::GetVersionRequest()); }), HasSubstr("unplugged"));
}

TEST(Dlpc350Client, EndlessStaleRepliesGiveUp) {
  // A device that always answers with a wrong sequence number.
  struct Liar final : HidTransport {
    std::string Name() const override { return "liar"; }
    void Write(const dlpc350::Report&) override {}
    int Read(dlpc350::Report* report, int timeout_ms) override {
      if (timeout_ms == 0) return -1;
      *report = dlpc350::EncodeReply(0, false, false, {})[0];
      return 64;
    }
  } liar;
  Dlpc350Client client(&liar);
  EXPECT_EQ(InputErrorText([&] { client.Write(dlpc350::LedCurrentRequest(1, 1, 1)); }),
            "liar: replies to LED_CURRENT (0x0B01) carry the wrong sequence number. Power-cycle the projector; if "
            "it persists set match_sequence: false in the station file");
  Dlpc350ClientOptions lax;
  lax.match_sequence = false;
  Dlpc350Client lax_client(&liar, lax);
  EXPECT_NO_THROW(lax_client.Write(dlpc350::LedCurrentRequest(1, 1, 1)));
  Dlpc350ClientOptions bad;
  bad.reply_timeout_ms = 0;
  EXPECT_EQ(InputErrorText([&] { Dlpc350Client c(&liar, bad); }),
            "Dlpc350ClientOptions: reply_timeout_ms = 0; must be > 0. Fix the option and run again");
}

}  // namespace
}  // namespace stria
