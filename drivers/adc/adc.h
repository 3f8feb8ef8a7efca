// The 16-channel USB ADC card: one small interface, a libusb backend speaking
// protocol.h, and (sim_adc.h) a simulated card driven by the physics model.
//
//   AdcOptions o;                        // VID:PID, channels, range, rate
//   Result<std::unique_ptr<AdcDevice>> adc = OpenUsbAdc(o);   // error names it
//   (*adc)->Start();
//   std::vector<AdcBlock> blocks;
//   std::vector<AdcEvent> events;
//   (*adc)->Poll(20, &blocks, &events);   // decoded frames, overruns, unplugs
//
// Gaps (overrun, transfer error, unplug) are never bridged: the first block
// after one has gap_before set, with the reason. After an unplug the device is
// reopened by polling for it, and acquisition restarts by itself.
// Threading: an AdcDevice belongs to the thread that polls it (the acquisition
// thread); Poll neither allocates per frame nor blocks beyond its timeout.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "drivers/clock.h"
#include "formats/key_table.h"

namespace tensorcal::drivers::adc {

// The one definition of the card's defaults: the daemon's [adc] keys
// (AdcKeys) and the operator tools take theirs from these initialisers.
struct AdcOptions {
  uint16_t vid = 0x3063;  // set from `lsusb` for the card in hand
  uint16_t pid = 0x2852;
  std::string serial;  // empty: the first card with VID:PID
  int first_channel = 0;
  int last_channel = 11;    // the rig's 12 axes, s1x … s4z, on channels 0..11
  double range_v = 10;      // ±10, ±5 or ±2.5 V
  uint32_t rate_hz = 1000;  // frames per second
  int transfers = 4;        // bulk transfers in flight
  double transfer_ms = 10;  // data per transfer
  int control_timeout_ms = 1000;
  int reconnect_poll_ms = 200;  // how often to look for an unplugged card

  bool IsValid(std::string* error) const;
  int channels() const { return last_channel - first_channel + 1; }
};

struct AdcBlock {
  uint64_t first_frame = 0;  // frames since Start, counted by the driver
  int channels = 0;
  std::vector<uint16_t> codes;  // frames × channels, interleaved
  Timestamp at;                 // arrival of the data that completed the block
  bool gap_before = false;      // frames were lost just before this block
  std::string gap_reason;
  size_t frames() const { return channels ? codes.size() / channels : 0; }
};

struct AdcEvent {
  enum class Kind { kOverrun, kTransferError, kOddTransfer, kUnplugged, kReconnected };
  Kind kind;
  std::string detail;
  Timestamp at;
};

struct AdcCounters {
  uint64_t transfers = 0, bytes = 0, frames = 0;
  uint64_t short_transfers = 0, odd_transfers = 0, errors = 0, overruns = 0, unplugs = 0;
};

class AdcDevice {
 public:
  virtual ~AdcDevice() = default;
  // CONFIGURE, START, and the bulk transfers.
  virtual Status Start() = 0;
  virtual Status Stop() = 0;
  // Handles the card for up to timeout_ms; appends what arrived.
  virtual Status Poll(int timeout_ms, std::vector<AdcBlock>* blocks,
                      std::vector<AdcEvent>* events) = 0;
  virtual const AdcCounters& counters() const = 0;
  virtual std::string name() const = 0;
};

Result<std::unique_ptr<AdcDevice>> OpenUsbAdc(const AdcOptions& options);

// The card's keys, each prefix + its name ("adc." + "rate_hz"), with
// AdcOptions' defaults: vid, pid, serial, first_channel, last_channel, range_v,
// rate_hz, transfers, transfer_ms. A change of any reopens the card.
std::vector<formats::Key<AdcOptions>> AdcKeys(const std::string& prefix);
// "3063": a USB id as lsusb shows it; and the check of one ("" : good).
std::string UsbIdText(uint16_t id);
std::string CheckUsbId(const std::string& text);

}  // namespace tensorcal::drivers::adc
