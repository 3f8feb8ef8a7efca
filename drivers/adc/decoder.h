// Bulk-transfer bytes to whole frames of codes (no I/O); codes to volts are
// protocol::CodeToVolts, and to nT rig::Processor.
//
// A transfer need not end on a frame (or even a sample) boundary: the decoder
// carries the tail over to the next transfer. After a gap, Reset() drops it.
//
//   FrameDecoder dec(12);                  // channels per frame
//   std::vector<uint16_t> codes;
//   dec.Feed(transfer_bytes, &codes);      // appends whole frames only
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace tensorcal::drivers::adc {

class FrameDecoder {
 public:
  explicit FrameDecoder(int channels) : frame_bytes_(2 * static_cast<size_t>(channels)) {}
  // Appends the frames completed by these bytes; returns how many.
  size_t Feed(std::span<const uint8_t> bytes, std::vector<uint16_t>* codes);
  void Reset() { carried_ = 0; }
  size_t carried_bytes() const { return carried_; }

 private:
  size_t frame_bytes_;
  uint8_t carry_[64] = {};
  size_t carried_ = 0;
};

}  // namespace tensorcal::drivers::adc
