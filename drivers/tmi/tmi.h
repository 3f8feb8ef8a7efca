// The total-field magnetometer: one small interface, a serial backend, and a
// simulated instrument that writes to a pty (docs/protocols.md#magnetometer).
//
//   SerialOptions o;
//   o.device = "/dev/ttyUSB0";
//   Result<std::unique_ptr<TmiSource>> tmi = OpenSerialTmi(o);   // error names the port
//   std::vector<TmiReading> got;
//   Status s = (*tmi)->Poll(500, &got);                          // appends readings
//
// Threading: a TmiSource belongs to the thread that polls it.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "drivers/clock.h"
#include "drivers/tmi/line_parser.h"

namespace tensorcal::drivers::tmi {

struct TmiReading {
  double field_nT = 0;
  int quality = -1;                   // -1 when the instrument gives none
  std::optional<double> device_time;  // the instrument's clock, seconds of the day
  Timestamp at;                       // when the line arrived
  std::string line;  // the line as received (serial and replay), for captures
};

// What the instrument said that was no reading, and why the driver rejected
// it: a line the parser refused (serial), registers out of range (Modbus).
struct TmiRejected {
  Timestamp at;      // when it arrived
  std::string what;  // the line as received, or the values read
  std::string why;   // the parser's or the driver's reason
};
// A source holds at most this many rejections between two TakeRejected calls;
// beyond, they are only counted (garbage, low_quality).
inline constexpr size_t kMaxRejectedHeld = 256;

// What a source rejected since the last TakeRejected, bounded.
class RejectedHold {
 public:
  void Add(TmiRejected r) {
    if (held_.size() < kMaxRejectedHeld) held_.push_back(std::move(r));
  }
  void MoveTo(std::vector<TmiRejected>* out) {
    for (TmiRejected& r : held_) out->push_back(std::move(r));
    held_.clear();
  }

 private:
  std::vector<TmiRejected> held_;
};

struct TmiCounters {
  uint64_t lines = 0;        // whole lines received
  uint64_t readings = 0;     // accepted
  uint64_t low_quality = 0;  // parsed but below the quality threshold: dropped
  uint64_t garbage = 0;      // lines that are not readings
  uint64_t overlong = 0;     // runs of bytes without a line end, dropped
};

class TmiSource {
 public:
  virtual ~TmiSource() = default;
  // Waits up to timeout_ms for data and appends every accepted reading. An error
  // (device gone, read failure) names the device.
  virtual Status Poll(int timeout_ms, std::vector<TmiReading>* out) = 0;
  virtual const TmiCounters& counters() const = 0;
  // Moves what was rejected since the last call to the end of *out, so that a
  // capture records it (at most kMaxRejectedHeld). Default: the source keeps
  // none.
  virtual void TakeRejected(std::vector<TmiRejected>* out) { static_cast<void>(out); }
  // "serial:/dev/ttyUSB0"
  virtual std::string name() const = 0;
};

struct SerialOptions {
  std::string device;  // e.g. /dev/ttyUSB0
  int baud = 115200;   // GSM-19 base station default
  char parity = 'N';   // N, E or O
  int data_bits = 8;   // 7 or 8
  int stop_bits = 1;   // 1 or 2
  ParserOptions parser;

  bool IsValid(std::string* error) const;
};

// Opens and configures the port (raw, 8N1 by default) and locks it; fails if it
// is missing, not a serial port, or held by another program.
Result<std::unique_ptr<TmiSource>> OpenSerialTmi(const SerialOptions& options);

}  // namespace tensorcal::drivers::tmi
