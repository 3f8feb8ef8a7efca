// A USB2852-class card emulated at the usbdevfs level with umockdev's ioctl
// emulation, so the libusb driver is tested through real libusb. The process must
// run under umockdev-wrapper (CTest does that).
//
// The card answers the vendor requests of drivers/adc/protocol.h and streams a
// known pattern (Code(frame, channel)) on endpoint 0x86, in transfers whose
// lengths the test chooses; it can drop frames with an overrun, and be unplugged
// and replugged.
#pragma once

#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "drivers/adc/protocol.h"

typedef struct _UMockdevTestbed UMockdevTestbed;
typedef struct _UMockdevIoctlBase UMockdevIoctlBase;
typedef struct _UMockdevIoctlClient UMockdevIoctlClient;
typedef struct _UMockdevIoctlData UMockdevIoctlData;

namespace tensorcal::testing {

class UsbCardEmulator {
 public:
  struct Options {
    uint16_t vid = 0x3063;
    uint16_t pid = 0x2852;
    std::string serial = "TC0001";
  };
  static bool InMockEnvironment();
  explicit UsbCardEmulator(Options o);
  ~UsbCardEmulator();

  // The code of `channel` (absolute, 0..15) in the card's frame `frame`.
  static uint16_t Code(uint64_t frame, int channel) {
    return static_cast<uint16_t>(32768 + (frame * 37 + channel * 2003) % 20000 - 10000);
  }
  // Bulk transfers end after these many bytes, cycling (0: fill the buffer).
  void SetTransferLengths(std::vector<size_t> lengths);
  // Stream no more than this many frames in all (transfers wait beyond it).
  void SetFrameLimit(uint64_t frames);
  // When the stream reaches `at_frame`, drop `lost` frames and flag an overrun.
  void InjectOverrun(uint64_t at_frame, uint64_t lost);
  // The next bulk transfer fails with this URB status (e.g. -EPROTO), no data.
  void FailNextBulk(int status);
  void Unplug();
  void Replug();

  std::optional<drivers::adc::protocol::Configure> config();
  bool running();
  uint64_t frames_streamed();
  int status_reads();

 private:
  static int OnIoctl(UMockdevIoctlBase* handler, UMockdevIoctlClient* client, void* self);
  bool Handle(UMockdevIoctlClient* client);
  void AddDevice();
  void Pump();  // fills waiting bulk transfers while data may flow; under mu_
  bool Fill(UMockdevIoctlData* urb);  // under mu_

  Options o_;
  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  std::mutex mu_;
  std::deque<UMockdevIoctlData*> done_;     // completed URBs, for REAPURB
  std::deque<UMockdevIoctlData*> waiting_;  // bulk URBs waiting for data
  std::optional<drivers::adc::protocol::Configure> config_;
  bool running_ = false, unplugged_ = false, overrun_flag_ = false;
  uint64_t limit_ = UINT64_MAX;
  uint64_t card_frame_ = 0;   // next frame of the card's pattern
  uint64_t streamed_ = 0;     // frames streamed (lost ones not counted)
  size_t byte_in_frame_ = 0;  // bytes of card_frame_ already sent
  std::optional<std::pair<uint64_t, uint64_t>> overrun_;
  std::vector<size_t> lengths_;
  size_t next_length_ = 0;
  int status_reads_ = 0;
  int fail_next_ = 0;
};

}  // namespace tensorcal::testing
