// The USB2852-class card's command set (docs/protocols.md#adc-card), in one file so that
// a card's real command set can be dropped in. Nothing here does I/O.
//
// Contract assumed of the card (and kept by the test emulator):
// - CONFIGURE is a vendor OUT request with an 8-byte payload (see Configure);
//   START and STOP have no payload; STATUS is a vendor IN request of 4 bytes.
// - Samples stream on bulk IN endpoint 0x86 as u16 little-endian codes,
//   interleaved first..last channel; a transfer may end anywhere in a frame.
// - On a FIFO overrun the card drops whole frames, sets the overrun flag, and
//   holds the bulk stream until the host has read STATUS (which clears the flag),
//   so the host can mark the gap exactly where it happened.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>

#include "common/result.h"

namespace tensorcal::drivers::adc::protocol {

inline constexpr uint8_t kVendorOut = 0x40;  // bmRequestType: vendor, device, OUT
inline constexpr uint8_t kVendorIn = 0xC0;   // bmRequestType: vendor, device, IN
inline constexpr uint8_t kConfigure = 0x01;
inline constexpr uint8_t kStart = 0x02;
inline constexpr uint8_t kStop = 0x03;
inline constexpr uint8_t kStatus = 0x04;
inline constexpr uint8_t kBulkIn = 0x86;
inline constexpr int kInterface = 0;
inline constexpr int kChannels = 16;
inline constexpr uint32_t kMaxAggregateRate = 250000;  // samples/s, all channels
inline constexpr uint32_t kMinAggregateRate = 31;

enum class Range : uint8_t { k10V = 0, k5V = 1, k2V5 = 2 };
double RangeVolts(Range r);
std::optional<Range> RangeFromVolts(double volts);

struct Configure {
  uint8_t first_channel = 0;
  uint8_t last_channel = 15;
  Range range = Range::k10V;
  uint32_t rate = 1000;  // frames/s
};
std::array<uint8_t, 8> EncodeConfigure(const Configure& c);
Result<Configure> DecodeConfigure(std::span<const uint8_t> payload);

struct CardStatus {
  bool running = false;
  bool overrun = false;
  uint16_t fifo_fill = 0;
};
std::array<uint8_t, 4> EncodeStatus(const CardStatus& s);
CardStatus DecodeStatus(std::span<const uint8_t, 4> bytes);

// The card's codes, the one definition of code to volts: offset binary, 32768
// at 0 V, ±range_v at full scale. volts = (code − 32768)/32768 · range.
inline constexpr double kZeroCode = 32768.0;
// Volts per code step (exact: a division by a power of two).
inline constexpr double VoltsPerCode(double range_v) { return range_v / 32768.0; }
inline double CodeToVolts(uint16_t code, double range_v) {
  return (static_cast<double>(code) - kZeroCode) * VoltsPerCode(range_v);
}
// The code nearest a voltage, clamped to the card's 0..65535.
inline uint16_t VoltsToCode(double volts, double range_v) {
  return static_cast<uint16_t>(
      std::clamp(std::round(volts / VoltsPerCode(range_v) + kZeroCode), 0.0, 65535.0));
}

}  // namespace tensorcal::drivers::adc::protocol
