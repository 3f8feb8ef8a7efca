// The USB2852-class card's command set.
#include "drivers/adc/protocol.h"

#include <cmath>

namespace tensorcal::drivers::adc::protocol {

double RangeVolts(Range r) {
  switch (r) {
    case Range::k10V:
      return 10.0;
    case Range::k5V:
      return 5.0;
    case Range::k2V5:
      return 2.5;
  }
  return 10.0;
}

std::optional<Range> RangeFromVolts(double v) {
  for (Range r : {Range::k10V, Range::k5V, Range::k2V5}) {
    if (std::abs(RangeVolts(r) - v) < 1e-9) return r;
  }
  return std::nullopt;
}

std::array<uint8_t, 8> EncodeConfigure(const Configure& c) {
  return {c.first_channel,
          c.last_channel,
          static_cast<uint8_t>(c.range),
          0,
          static_cast<uint8_t>(c.rate & 0xff),
          static_cast<uint8_t>((c.rate >> 8) & 0xff),
          static_cast<uint8_t>((c.rate >> 16) & 0xff),
          static_cast<uint8_t>((c.rate >> 24) & 0xff)};
}

Result<Configure> DecodeConfigure(std::span<const uint8_t> p) {
  if (p.size() != 8)
    return Error("CONFIGURE payload must be 8 bytes, got " + std::to_string(p.size()));
  Configure c;
  c.first_channel = p[0];
  c.last_channel = p[1];
  if (c.first_channel > c.last_channel || c.last_channel >= kChannels) {
    return Error("CONFIGURE: channels " + std::to_string(p[0]) + ".." +
                 std::to_string(p[1]) + " are not a range within 0..15");
  }
  if (p[2] > 2)
    return Error("CONFIGURE: range code " + std::to_string(p[2]) + " is not 0, 1 or 2");
  c.range = static_cast<Range>(p[2]);
  c.rate = static_cast<uint32_t>(p[4]) | (static_cast<uint32_t>(p[5]) << 8) |
           (static_cast<uint32_t>(p[6]) << 16) | (static_cast<uint32_t>(p[7]) << 24);
  const uint64_t aggregate =
      static_cast<uint64_t>(c.rate) * (c.last_channel - c.first_channel + 1);
  if (c.rate == 0 || aggregate > kMaxAggregateRate || aggregate < kMinAggregateRate) {
    return Error("CONFIGURE: " + std::to_string(aggregate) +
                 " samples/s is outside 31..250000");
  }
  return c;
}

std::array<uint8_t, 4> EncodeStatus(const CardStatus& s) {
  return {static_cast<uint8_t>((s.running ? 1 : 0) | (s.overrun ? 2 : 0)), 0,
          static_cast<uint8_t>(s.fifo_fill & 0xff),
          static_cast<uint8_t>(s.fifo_fill >> 8)};
}

CardStatus DecodeStatus(std::span<const uint8_t, 4> b) {
  return {(b[0] & 1) != 0, (b[0] & 2) != 0, static_cast<uint16_t>(b[2] | (b[3] << 8))};
}

}  // namespace tensorcal::drivers::adc::protocol
