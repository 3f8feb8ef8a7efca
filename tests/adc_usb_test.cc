// The libusb ADC driver through real libusb, against a card emulated at the
// usbdevfs level by umockdev (tests/usb_card_emulator.h). Run by CTest under
// umockdev-wrapper.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cerrno>
#include <chrono>
#include <thread>

#include "drivers/adc/adc.h"
#include "tests/usb_card_emulator.h"

namespace tensorcal::drivers::adc {
namespace {

using ::testing::HasSubstr;
using testing::UsbCardEmulator;

class AdcUsb : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!UsbCardEmulator::InMockEnvironment()) {
      GTEST_SKIP() << "needs umockdev's preload: run under umockdev-wrapper (CTest does)";
    }
    card_ = std::make_unique<UsbCardEmulator>(UsbCardEmulator::Options());
    opt_.first_channel = 0;
    opt_.last_channel = 11;  // s1x … s4z
    opt_.rate_hz = 1000;
    opt_.reconnect_poll_ms = 20;
  }

  std::unique_ptr<AdcDevice> Open() {
    auto d = OpenUsbAdc(opt_);
    EXPECT_TRUE(d) << d.error();
    return d ? std::move(*d) : nullptr;
  }

  // Polls until `frames` frames arrived (or an event of `until` kind), 5 s at most.
  void PollUntil(AdcDevice* d, uint64_t frames,
                 std::optional<AdcEvent::Kind> until = std::nullopt) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < end) {
      ASSERT_TRUE(d->Poll(10, &blocks_, &events_));
      if (until) {
        for (const AdcEvent& e : events_) {
          if (e.kind == *until) return;
        }
      } else if (d->counters().frames >= frames) {
        ASSERT_TRUE(d->Poll(0, &blocks_, &events_));  // collect the last block
        return;
      }
    }
    FAIL() << "timed out with " << d->counters().frames << " frames";
  }

  // Every decoded frame against the card's pattern, card frame = frame + offset.
  void ExpectPattern(const AdcBlock& b, uint64_t card_offset) {
    for (size_t k = 0; k < b.frames(); ++k) {
      for (int c = 0; c < b.channels; ++c) {
        ASSERT_EQ(b.codes[k * b.channels + c],
                  UsbCardEmulator::Code(b.first_frame + k + card_offset,
                                        opt_.first_channel + c))
            << "frame " << b.first_frame + k << " channel " << c;
      }
    }
  }

  std::unique_ptr<UsbCardEmulator> card_;
  AdcOptions opt_;
  std::vector<AdcBlock> blocks_;
  std::vector<AdcEvent> events_;
};

TEST_F(AdcUsb, ConfiguresTheCardAndStreamsEveryFrameInOrder) {
  card_->SetFrameLimit(500);
  auto d = Open();
  ASSERT_TRUE(d);
  ASSERT_TRUE(d->Start());
  const auto cfg = card_->config();
  ASSERT_TRUE(cfg);
  EXPECT_EQ(cfg->first_channel, 0);
  EXPECT_EQ(cfg->last_channel, 11);
  EXPECT_EQ(cfg->range, protocol::Range::k10V);
  EXPECT_EQ(cfg->rate, 1000u);
  EXPECT_TRUE(card_->running());
  PollUntil(d.get(), 500);
  uint64_t next = 0;
  for (const AdcBlock& b : blocks_) {
    EXPECT_EQ(b.first_frame, next);
    EXPECT_FALSE(b.gap_before);
    EXPECT_GT(b.at.mono_ns, 0);
    ExpectPattern(b, 0);
    next += b.frames();
  }
  EXPECT_EQ(next, 500u);
  EXPECT_EQ(d->counters().bytes, 500u * 12 * 2);
  ASSERT_TRUE(d->Stop());
  EXPECT_FALSE(card_->running());
}

TEST_F(AdcUsb, FramesSplitAcrossTransfersOfAnyLengthAreReassembled) {
  card_->SetTransferLengths({33, 7, 100, 1, 64, 24, 5});  // odd, tiny, mid-sample
  card_->SetFrameLimit(300);
  auto d = Open();
  ASSERT_TRUE(d);
  ASSERT_TRUE(d->Start());
  PollUntil(d.get(), 300);
  uint64_t total = 0;
  for (const AdcBlock& b : blocks_) {
    ExpectPattern(b, 0);
    total += b.frames();
  }
  EXPECT_EQ(total, 300u);
  EXPECT_GT(d->counters().odd_transfers, 0u);
  EXPECT_GT(d->counters().short_transfers, 0u);
  EXPECT_TRUE(std::any_of(events_.begin(), events_.end(), [](const AdcEvent& e) {
    return e.kind == AdcEvent::Kind::kOddTransfer;
  }));
}

TEST_F(AdcUsb, AnOverrunIsReportedAndMarkedWhereTheFramesWereLost) {
  card_->InjectOverrun(200, 50);
  card_->SetFrameLimit(400);
  auto d = Open();
  ASSERT_TRUE(d);
  ASSERT_TRUE(d->Start());
  PollUntil(d.get(), 400);
  int gaps = 0;
  for (const AdcBlock& b : blocks_) {
    if (b.gap_before) {
      ++gaps;
      EXPECT_EQ(b.first_frame, 200u);  // exactly where the card dropped frames
      EXPECT_THAT(b.gap_reason, HasSubstr("FIFO overrun"));
    }
    ExpectPattern(b, b.first_frame >= 200 ? 50 : 0);  // 50 frames really are missing
  }
  EXPECT_EQ(gaps, 1);
  EXPECT_EQ(d->counters().overruns, 1u);
  ASSERT_FALSE(events_.empty());
  EXPECT_TRUE(std::any_of(events_.begin(), events_.end(), [](const AdcEvent& e) {
    return e.kind == AdcEvent::Kind::kOverrun &&
           e.detail.find("adc 3063:2852: FIFO overrun") != std::string::npos;
  }));
}

TEST_F(AdcUsb, AnUnpluggedCardIsReportedReopenedAndTheGapMarked) {
  card_->SetFrameLimit(100);
  auto d = Open();
  ASSERT_TRUE(d);
  ASSERT_TRUE(d->Start());
  PollUntil(d.get(), 100);
  card_->Unplug();
  PollUntil(d.get(), 0, AdcEvent::Kind::kUnplugged);
  EXPECT_EQ(d->counters().unplugs, 1u);
  // Gone for a while: the driver keeps looking without erroring.
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(d->Poll(10, &blocks_, &events_));
  card_->SetFrameLimit(200);
  card_->Replug();
  PollUntil(d.get(), 0, AdcEvent::Kind::kReconnected);
  ASSERT_TRUE(card_->config());  // reconfigured and restarted by the driver
  EXPECT_TRUE(card_->running());
  PollUntil(d.get(), 200);
  const auto gap = std::find_if(blocks_.begin(), blocks_.end(),
                                [](const AdcBlock& b) { return b.gap_before; });
  ASSERT_NE(gap, blocks_.end());
  EXPECT_EQ(gap->first_frame, 100u);
  EXPECT_THAT(gap->gap_reason, HasSubstr("unplugged for"));
  ExpectPattern(*gap, 0);
}

TEST_F(AdcUsb, ATransferErrorRestartsAcquisitionAfterAMarkedGap) {
  card_->SetTransferLengths({100});  // transfers end mid-frame: alignment matters
  card_->SetFrameLimit(100);
  auto d = Open();
  ASSERT_TRUE(d);
  ASSERT_TRUE(d->Start());
  PollUntil(d.get(), 100);
  card_->FailNextBulk(-EPROTO);
  card_->SetFrameLimit(400);
  PollUntil(d.get(), 250);
  EXPECT_EQ(d->counters().errors, 1u);
  EXPECT_TRUE(std::any_of(events_.begin(), events_.end(), [](const AdcEvent& e) {
    return e.kind == AdcEvent::Kind::kTransferError &&
           e.detail.find("bulk transfer on endpoint 0x86: LIBUSB_TRANSFER_ERROR") !=
               std::string::npos;
  }));
  const auto gap = std::find_if(blocks_.begin(), blocks_.end(),
                                [](const AdcBlock& b) { return b.gap_before; });
  ASSERT_NE(gap, blocks_.end());
  EXPECT_THAT(gap->gap_reason, HasSubstr("transfer error LIBUSB_TRANSFER_ERROR"));
  // Before the gap the frames are the card's in order; after it, the restarted
  // stream is again whole frames in order, from wherever the card resumed.
  for (auto b = blocks_.begin(); b != gap; ++b) ExpectPattern(*b, 0);
  std::optional<uint64_t> offset;
  for (uint64_t m = gap->first_frame; m < gap->first_frame + 100 && !offset; ++m) {
    if (gap->codes[0] == UsbCardEmulator::Code(m, 0) &&
        gap->codes[1] == UsbCardEmulator::Code(m, 1)) {
      offset = m - gap->first_frame;
    }
  }
  ASSERT_TRUE(offset) << "the stream after the restart is not frame-aligned";
  for (auto b = gap; b != blocks_.end(); ++b) {
    EXPECT_FALSE(b != gap && b->gap_before);
    ExpectPattern(*b, *offset);
  }
}

TEST_F(AdcUsb, TheSerialNumberSelectsTheCard) {
  opt_.serial = "TC0001";
  EXPECT_TRUE(Open());
  opt_.serial = "OTHER";
  const auto d = OpenUsbAdc(opt_);
  ASSERT_FALSE(d);
  EXPECT_THAT(d.error(),
              HasSubstr("adc 3063:2852 serial OTHER: no card with serial OTHER"));
}

TEST_F(AdcUsb, AMissingCardAndABadConfigurationAreNamed) {
  opt_.vid = 0x1234;
  auto d = OpenUsbAdc(opt_);
  ASSERT_FALSE(d);
  EXPECT_THAT(d.error(), HasSubstr("adc 1234:2852: not found"));
  opt_.vid = 0x3063;
  opt_.rate_hz = 100000;  // 1.2 MS/s aggregate
  d = OpenUsbAdc(opt_);
  ASSERT_FALSE(d);
  EXPECT_THAT(d.error(), HasSubstr("1200000 samples/s is outside 31..250000"));
}

}  // namespace
}  // namespace tensorcal::drivers::adc
