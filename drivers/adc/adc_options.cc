// The ADC card's options, shared by every backend: their keys and their check.
#include <cstdio>
#include <limits>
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

std::string UsbIdText(uint16_t id) {
  char b[8];
  std::snprintf(b, sizeof b, "%04x", static_cast<unsigned>(id));
  return b;
}

std::string CheckUsbId(const std::string& s) {
  if (s.size() != 4 || s.find_first_not_of("0123456789abcdefABCDEF") != std::string::npos)
    return "expected 4 hex digits, as lsusb shows";
  return "";
}

namespace {

using formats::Key;
using formats::KeyValue;

// A 16-bit USB id, written as lsusb shows it.
template <typename F>
Key<AdcOptions> UsbId(std::string name, F field, uint16_t def, std::string comment) {
  Key<AdcOptions> k = formats::Text<AdcOptions>(
      std::move(name), [](auto& o) -> auto& { return o.serial; }, UsbIdText(def), {},
      std::move(comment), formats::Reload::kReopen);
  k.spec.check = [](const KeyValue& v) { return CheckUsbId(std::get<std::string>(v)); };
  k.get = [field](const AdcOptions& o) { return KeyValue(UsbIdText(field(o))); };
  k.set = [field](AdcOptions* o, const KeyValue& v) {
    field(*o) = static_cast<uint16_t>(std::stoul(std::get<std::string>(v), nullptr, 16));
  };
  return k;
}

}  // namespace

std::vector<formats::Key<AdcOptions>> AdcKeys(const std::string& prefix) {
  using formats::Integer;
  using formats::Number;
  const AdcOptions d;
  const formats::Reload kReopen = formats::Reload::kReopen;
  const double kInf = std::numeric_limits<double>::infinity();
  return {
      UsbId(
          prefix + "vid", [](auto& o) -> auto& { return o.vid; }, d.vid, "from lsusb"),
      UsbId(
          prefix + "pid", [](auto& o) -> auto& { return o.pid; }, d.pid, ""),
      formats::Text<AdcOptions>(
          prefix + "serial", [](auto& o) -> auto& { return o.serial; }, d.serial, {},
          "empty: the first card with VID:PID", kReopen),
      Integer<AdcOptions>(
          prefix + "first_channel", [](auto& o) -> auto& { return o.first_channel; },
          d.first_channel, {0, 15}, "", kReopen),
      Integer<AdcOptions>(
          prefix + "last_channel", [](auto& o) -> auto& { return o.last_channel; },
          d.last_channel, {0, 15}, "", kReopen),
      Number<AdcOptions>(
          prefix + "range_v", [](auto& o) -> auto& { return o.range_v; }, d.range_v,
          {0, kInf, true}, "10, 5 or 2.5", kReopen),
      Integer<AdcOptions>(
          prefix + "rate_hz", [](auto& o) -> auto& { return o.rate_hz; }, d.rate_hz,
          {1, 250000}, "frames per second", kReopen),
      Integer<AdcOptions>(
          prefix + "transfers", [](auto& o) -> auto& { return o.transfers; }, d.transfers,
          {1, 64}, "bulk transfers in flight", kReopen),
      Number<AdcOptions>(
          prefix + "transfer_ms", [](auto& o) -> auto& { return o.transfer_ms; },
          d.transfer_ms, {0, 1000, true}, "data per transfer", kReopen),
  };
}

}  // namespace tensorcal::drivers::adc
