// Validation of the ADC card's options, shared by every backend.
#include <string>

#include "drivers/adc/adc.h"
#include "drivers/adc/protocol.h"

namespace tensorcal::drivers::adc {

bool AdcOptions::IsValid(std::string* error) const {
  auto bad = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (first_channel < 0 || last_channel >= protocol::kChannels ||
      first_channel > last_channel) {
    return bad("channels must be a range within 0..15");
  }
  if (!protocol::RangeFromVolts(range_v)) return bad("range must be 10, 5 or 2.5 (V)");
  const uint64_t aggregate = static_cast<uint64_t>(rate_hz) * channels();
  if (aggregate < protocol::kMinAggregateRate ||
      aggregate > protocol::kMaxAggregateRate) {
    return bad("rate × channels = " + std::to_string(aggregate) +
               " samples/s is outside 31..250000");
  }
  if (transfers < 1 || transfers > 64 || !(transfer_ms > 0))
    return bad("transfers must be 1..64 and transfer_ms > 0");
  return true;
}

}  // namespace tensorcal::drivers::adc
